"""What the Python tests share."""

import numpy as np


def random_shapes(seed, n=20):
    """`n` shapes (q2, q3, q5, q7, q9, rad) drawn uniformly over the joints' ranges."""
    rng = np.random.default_rng(seed)
    return [
        [
            rng.uniform(0, np.pi / 2),
            rng.uniform(0, np.pi / 2),
            rng.uniform(-np.pi, np.pi),
            rng.uniform(0, np.pi),
            rng.uniform(-np.pi, np.pi),
        ]
        for _ in range(n)
    ]

"""The free-falling cat robot as a Gymnasium environment.

The robot of "Effect of Swing Legs on Turning Motion of a Free-Falling Cat
Robot", flown by the exact solver of the Rust ``env`` crate. ``import catrobot``
registers two ids:

* ``CatRobot-v0``: the model's exact 2 m drop, upside down, zero spin.
* ``CatRobotRobust-v0``: randomised releases and robots (the ``robust`` preset).

>>> import gymnasium as gym, catrobot
>>> env = gym.make("CatRobot-v0")
>>> obs, info = env.reset(seed=0)
>>> envs = gym.make_vec("CatRobot-v0", num_envs=64, vectorization_mode="vector_entry_point")
"""

import gymnasium

from catrobot._catrobot import ACT_DIM, ACT_NAMES, OBS_DIM, OBS_NAMES, mass_properties, mjcf, urdf
from catrobot.envs import CatRobotEnv, CatRobotVectorEnv

__all__ = [
    "mjcf",
    "urdf",
    "mass_properties",
    "ACT_DIM",
    "ACT_NAMES",
    "OBS_DIM",
    "OBS_NAMES",
    "CatRobotEnv",
    "CatRobotVectorEnv",
]

for _id, _preset in (("CatRobot-v0", "paper"), ("CatRobotRobust-v0", "robust")):
    if _id not in gymnasium.registry:
        gymnasium.register(
            id=_id,
            entry_point="catrobot.envs:CatRobotEnv",
            vector_entry_point="catrobot.envs:CatRobotVectorEnv",
            kwargs={"preset": _preset},
        )

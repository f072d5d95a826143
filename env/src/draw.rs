//! Random draws shared by the release ([`crate::release`]) and the sensors'
//! errors ([`crate::sensors`]), each from the caller's seeded stream.

use nalgebra::Vector3;
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// Uniform in [−a, a]; 0 (and nothing drawn) when `a` is 0.
pub(crate) fn uniform_within(a: f64, rng: &mut ChaCha8Rng) -> f64 {
    if a > 0.0 {
        rng.random_range(-a..=a)
    } else {
        0.0
    }
}

/// A direction uniform on the sphere: a point drawn uniformly in the unit
/// ball (rejection from the cube), normalised.
pub(crate) fn random_axis(rng: &mut ChaCha8Rng) -> Vector3<f64> {
    loop {
        let v = Vector3::from_fn(|_, _| rng.random_range(-1.0..=1.0));
        let n = v.norm();
        if n > 1e-3 && n <= 1.0 {
            break v / n;
        }
    }
}

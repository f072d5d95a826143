//! The figures of docs/model.md: flip angle, landing tilt, landing-ready shape.

use nalgebra::{Matrix3, UnitQuaternion, Vector3};

/// A body's belly normal (−z of its frame) in world coordinates, given the
/// rotation taking body axes into world axes.
#[inline]
pub fn belly_normal(body_to_world: &Matrix3<f64>) -> Vector3<f64> {
    -body_to_world.column(2).into_owned()
}

/// Flip phase φ = atan2(n_z, n_y) of a belly normal, rad (not unwrapped).
#[inline]
pub fn flip_phase(n: &Vector3<f64>) -> f64 {
    n.z.atan2(n.y)
}

/// Angle between a belly normal and world −z, degrees. 0 = perfectly upright.
#[inline]
pub fn tilt_deg(n: &Vector3<f64>) -> f64 {
    (-n.z / n.norm()).clamp(-1.0, 1.0).acos().to_degrees()
}

/// The unit quaternion (w, x, y, z), Hamilton, rotating body axes into world
/// axes, sign chosen with w ≥ 0.
/// A non-finite matrix gives NaNs (nalgebra's iterative fit would not end).
pub fn quat_wxyz(body_to_world: &Matrix3<f64>) -> [f64; 4] {
    if !body_to_world.iter().all(|x| x.is_finite()) {
        return [f64::NAN; 4];
    }
    let q = UnitQuaternion::from_matrix(body_to_world);
    let s = if q.w < 0.0 { -1.0 } else { 1.0 };
    [s * q.w, s * q.i, s * q.j, s * q.k]
}

/// Unwraps the flip phase in time. Feed it samples no more than a few
/// milliseconds apart (docs/model.md: 10 ms or finer).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlipTracker {
    start: f64,
    last_raw: f64,
    unwrapped: f64,
}

impl FlipTracker {
    pub fn new(n: &Vector3<f64>) -> Self {
        let phi = flip_phase(n);
        FlipTracker {
            start: phi,
            last_raw: phi,
            unwrapped: phi,
        }
    }

    pub fn sample(&mut self, n: &Vector3<f64>) {
        let phi = flip_phase(n);
        let mut d = phi - self.last_raw;
        d -= (d / std::f64::consts::TAU).round() * std::f64::consts::TAU;
        self.unwrapped += d;
        self.last_raw = phi;
    }

    /// φ(now) − φ(0), rad, signed.
    pub fn signed_flip_rad(&self) -> f64 {
        self.unwrapped - self.start
    }

    /// |φ(now) − φ(0)| in degrees: the model's flip angle. 180° rights the robot.
    pub fn flip_deg(&self) -> f64 {
        self.signed_flip_rad().abs().to_degrees()
    }
}

/// Within 10° of extended legs (q2, q3) and a straight waist (q7): docs/model.md.
pub const LANDING_READY_DEG: f64 = 10.0;

/// Landing-ready: legs within 10° of extended and waist within 10° of straight.
pub fn landing_ready(joints_rad: &[f64; 5]) -> bool {
    let lim = LANDING_READY_DEG.to_radians();
    joints_rad[0] <= lim && joints_rad[1] <= lim && joints_rad[3] <= lim
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tracker_unwraps_through_the_cut() {
        let n_at = |phi: f64| Vector3::new(0.0, phi.cos(), phi.sin());
        let mut t = FlipTracker::new(&n_at(1.5));
        let mut phi: f64 = 1.5;
        for _ in 0..100 {
            phi += 0.05;
            t.sample(&n_at(phi));
        }
        assert!((t.signed_flip_rad() - 5.0).abs() < 1e-12);
        assert!((t.flip_deg() - 5f64.to_degrees()).abs() < 1e-9);
    }

    #[test]
    fn tilt_of_upright_and_upside_down() {
        assert!(tilt_deg(&Vector3::new(0.0, 0.0, -1.0)).abs() < 1e-12);
        assert!((tilt_deg(&Vector3::new(0.0, 0.0, 1.0)) - 180.0).abs() < 1e-12);
        assert!((tilt_deg(&Vector3::new(0.0, 1.0, 0.0)) - 90.0).abs() < 1e-12);
    }

    #[test]
    fn quaternion_sign_convention() {
        let r = nalgebra::Rotation3::from_axis_angle(&Vector3::x_axis(), 3.0);
        let q = quat_wxyz(r.matrix());
        assert!(q[0] >= 0.0);
        let back =
            UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(q[0], q[1], q[2], q[3]));
        assert!((back.to_rotation_matrix().matrix() - r.matrix()).norm() < 1e-12);
    }
}

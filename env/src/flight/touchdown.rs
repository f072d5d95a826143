//! Touch-down: the lowest point of the robot's cylinders over the ground, and
//! the moment it reaches z = 0, located inside an RK4 step by the Illinois
//! method to 1e-10 s.

use super::Flight;
use crate::dynamics::{ShapeFrame, BACK, BODY_NAMES, FRONT};
use crate::servo::JointState;
use nalgebra::{Quaternion, UnitQuaternion, Vector3};

/// Radius of the gear's crossbar (a rod across the legs' tips), m: collision only.
pub const CROSSBAR_RADIUS_M: f64 = 0.005;

/// The moment of touch-down.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TouchDown {
    /// Time since release, s.
    pub time_s: f64,
    /// Index into [`BODY_NAMES`] of the body whose lowest point reached the ground.
    pub body: usize,
}

impl TouchDown {
    /// The body that touched, as [`BODY_NAMES`] names it.
    pub fn body_name(&self) -> &'static str {
        BODY_NAMES[self.body]
    }
}

impl Flight {
    /// Find the touch-down inside the step [tau0, tau0 + h] of the segment that
    /// started at `t_seg`, and stop the flight there.
    pub(super) fn locate_touchdown(
        &mut self,
        start: &[JointState; 5],
        accel: &[f64; 5],
        shape0: &ShapeFrame,
        t_seg: f64,
        tau0: f64,
        h: f64,
    ) {
        let eval = |me: &Self, dt: f64| {
            let mid = me.shape_at(start, accel, tau0 + 0.5 * dt);
            let end = me.shape_at(start, accel, tau0 + dt);
            let step = me.rk4(&me.attitude, shape0, &mid, &end, dt, None);
            let (z, body) = me.lowest_point(&step.attitude, &end, t_seg + tau0 + dt);
            (z, body, step, end)
        };
        let (mut a, mut fa) = (
            0.0,
            self.lowest_point(&self.attitude, shape0, t_seg + tau0).0,
        );
        let (mut b, mut fb) = (h, eval(self, h).0);
        let mut side = 0i32;
        for _ in 0..200 {
            if b - a <= 1e-10 {
                break;
            }
            let c = (a * fb - b * fa) / (fb - fa);
            let c = if c > a && c < b { c } else { 0.5 * (a + b) };
            let fc = eval(self, c).0;
            if fc > 0.0 && fc.abs() >= 1e-13 {
                a = c;
                fa = fc;
                if side == 1 {
                    fb *= 0.5;
                }
                side = 1;
            } else {
                b = c;
                fb = fc;
                if side == -1 {
                    fa *= 0.5;
                }
                side = -1;
            }
            if fc.abs() < 1e-13 {
                b = c;
                break;
            }
        }
        // `b` is on or just below the ground, within 1e-10 s of the touch-down.
        let (_, body, step, end) = eval(self, b);
        let time = t_seg + tau0 + b;
        self.shape = end;
        self.commit(step, time);
        self.elapsed_in_segment = tau0 + b;
        self.touchdown = Some(TouchDown { time_s: time, body });
    }

    /// Lowest z over every body's cylinders, and which body has it.
    pub(super) fn lowest_point(
        &self,
        attitude: &Quaternion<f64>,
        shape: &ShapeFrame,
        t: f64,
    ) -> (f64, usize) {
        let rot = UnitQuaternion::new_normalize(*attitude)
            .to_rotation_matrix()
            .into_inner();
        let com_z = self.com_position_at(t).z;
        let mp = &self.mp;
        let cyl_low =
            |centre_s: &Vector3<f64>, axis_world: &Vector3<f64>, half_len: f64, radius: f64| {
                let z = com_z + (rot.row(2) * (centre_s - shape.com))[0];
                let az = axis_world.z.clamp(-1.0, 1.0);
                z - half_len * az.abs() - radius * (1.0 - az * az).max(0.0).sqrt()
            };
        let mut best = (f64::INFINITY, 0usize);
        for (i, b) in shape.bodies.iter().enumerate() {
            let low = if i == FRONT || i == BACK {
                let axis = rot * b.rot.column(0);
                cyl_low(&b.com, &axis, 0.5 * mp.torso_length, mp.torso_radius)
            } else {
                let axis = rot * b.rot.column(2);
                let side = (mp.torso_radius - mp.leg_radius) * b.rot.column(1).into_owned();
                let l = 0.5 * mp.leg_length;
                // The legs' own centre: their centre of mass without a gear.
                let centre = match &mp.gear {
                    None => b.com,
                    Some(_) => b.com + (mp.leg_com_m - l) * b.rot.column(2),
                };
                let legs = cyl_low(&(centre + side), &axis, l, mp.leg_radius).min(cyl_low(
                    &(centre - side),
                    &axis,
                    l,
                    mp.leg_radius,
                ));
                match &mp.gear {
                    None => legs,
                    Some(g) => {
                        // The feet (balls) and the crossbar (a rod across the tips).
                        let down = -b.rot.column(2);
                        let lateral = b.rot.column(1).into_owned();
                        let pivot = centre - l * down;
                        let tip = pivot + mp.leg_length * down;
                        let feet = pivot + g.foot_reach_m(mp.leg_length) * down;
                        let z_of = |p_s: &Vector3<f64>| com_z + (rot.row(2) * (p_s - shape.com))[0];
                        let w = g.foot_offset_m * lateral;
                        let foot = (z_of(&(feet + w)).min(z_of(&(feet - w)))) - g.foot_radius_m;
                        let bar = z_of(&(tip + w)).min(z_of(&(tip - w))) - CROSSBAR_RADIUS_M;
                        legs.min(foot).min(bar)
                    }
                }
            };
            if low < best.0 {
                best = (low, i);
            }
        }
        best
    }
}

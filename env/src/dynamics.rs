//! Exact reduced-coordinate dynamics of the free-falling robot.
//!
//! Everything here is expressed in the shape frame S of docs/model.md (x toward the
//! head, y to the cat's left, z dorsal, origin at the waist point O). Given the
//! shape motion (q, q̇, q̈) of the five servo joints, [`ShapeFrame::new`]
//! computes every body's pose, its velocity and acceleration relative to S, the
//! locked inertia tensor about the centre of mass and the shape momentum `h`, so
//! that the total angular momentum about the centre of mass is
//!
//! ```text
//! L_S = I_lock(q) ω + h(q, q̇)
//! ```
//!
//! with ω the angular velocity of S (S coordinates). In free fall L is constant
//! in the world, so ω = I_lock⁻¹ (Rᵀ L − h): this is the base's whole equation
//! of motion. [`ShapeFrame::inverse_dynamics`] then gives the servo torques
//! (Kane's method: the generalized inertia forces of the five joint
//! coordinates), with the base acceleration ω̇ chosen so that dL/dt = 0.
//! Gravity is uniform, so it does no work on the shape and drops out in the
//! freely falling centre-of-mass frame.
//!
//! Joint order everywhere: q2 (fore-leg swing), q3 (hind-leg swing), q5 (front
//! twist), q7 (waist bend), q9 (back twist).

use crate::model::RobotModel;
use nalgebra::{Matrix3, Vector3};

/// Bodies with mass, in this order.
pub const BODY_NAMES: [&str; 4] = ["front_torso", "back_torso", "fore_legs", "hind_legs"];
/// Index of the front torso half F.
pub const FRONT: usize = 0;
/// Index of the back torso half B.
pub const BACK: usize = 1;
/// Index of the fore legs Lf.
pub const FORE_LEGS: usize = 2;
/// Index of the hind legs Lb.
pub const HIND_LEGS: usize = 3;

/// Constants of a model that the dynamics need, precomputed once.
#[derive(Debug, Clone, Copy)]
pub struct MassProperties {
    /// Masses of F, B, Lf, Lb, kg.
    pub mass: [f64; 4],
    pub total_mass: f64,
    /// Principal inertias about each body's centre of mass in its own frame, kg m².
    /// Torso: x along its axis. Legs: z along the legs (d = −z_L), y the pivot axis.
    pub inertia_body: [Vector3<f64>; 4],
    /// Torso length H, m.
    pub torso_length: f64,
    /// Torso radius R, m.
    pub torso_radius: f64,
    /// Leg radius r, m.
    pub leg_radius: f64,
    /// Leg length h, m.
    pub leg_length: f64,
    /// Distance of a leg pair's centre of mass from its pivot along d, m
    /// (h/2 without a gear).
    pub leg_com_m: f64,
    /// The landing gear, whose feet rest on their stops in flight.
    pub gear: Option<crate::gear::LandingGear>,
}

impl MassProperties {
    pub fn new(model: &RobotModel) -> Self {
        let (m_t, rr, hh) = (
            model.torso.mass_kg,
            model.torso.radius_m,
            model.torso.length_m,
        );
        let (r, h) = (model.legs.radius_m, model.legs.length_m);
        let torso = Vector3::new(
            0.5 * m_t * rr * rr,
            m_t * (3.0 * rr * rr + hh * hh) / 12.0,
            m_t * (3.0 * rr * rr + hh * hh) / 12.0,
        );
        // Two cylinders of m/2 at ±(R − r) along y_L, with the gear's
        // crossbar and feet when there is one.
        let leg = crate::gear::leg_mass(model);
        let m_l = leg.mass_kg;
        let legs = Vector3::from(leg.inertia);
        MassProperties {
            mass: [m_t, m_t, m_l, m_l],
            total_mass: 2.0 * (m_t + m_l),
            inertia_body: [torso, torso, legs, legs],
            torso_length: hh,
            torso_radius: rr,
            leg_radius: r,
            leg_length: h,
            leg_com_m: leg.com_from_pivot_m,
            gear: model.gear,
        }
    }
}

/// Shape motion of the five joints at one instant: angles (rad), rates (rad/s),
/// accelerations (rad/s²), order q2, q3, q5, q7, q9.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ShapeMotion {
    pub q: [f64; 5],
    pub qd: [f64; 5],
    pub qdd: [f64; 5],
}

/// One body's kinematics relative to S (S coordinates, positions from O).
#[derive(Debug, Clone, Copy)]
pub struct BodyKinematics {
    /// Rotation taking body axes into S axes.
    pub rot: Matrix3<f64>,
    /// Centre of mass, m.
    pub com: Vector3<f64>,
    /// Its velocity relative to S, m/s.
    pub com_vel: Vector3<f64>,
    /// Its acceleration relative to S, m/s².
    pub com_acc: Vector3<f64>,
    /// Angular velocity relative to S, rad/s.
    pub nu: Vector3<f64>,
    /// Time derivative of `nu` (of its S coordinates), rad/s².
    pub nu_dot: Vector3<f64>,
    /// Inertia about the centre of mass in S axes, kg m².
    pub inertia: Matrix3<f64>,
}

/// Everything that depends on the shape motion alone (not on the attitude).
#[derive(Debug, Clone, Copy)]
pub struct ShapeFrame {
    pub motion: ShapeMotion,
    pub bodies: [BodyKinematics; 4],
    /// Leg pivots P_F, P_B (S, from O), m.
    pub pivots: [Vector3<f64>; 2],
    /// Centre of mass of the robot (S, from O), its velocity and acceleration relative to S.
    pub com: Vector3<f64>,
    pub com_vel: Vector3<f64>,
    pub com_acc: Vector3<f64>,
    /// Locked inertia about the centre of mass, S axes, kg m².
    pub inertia_locked: Matrix3<f64>,
    pub inertia_locked_inv: Matrix3<f64>,
    /// Shape momentum about the centre of mass, S coordinates, kg m²/s.
    pub shape_momentum: Vector3<f64>,
}

/// Servo torques and the base motion they go with.
#[derive(Debug, Clone, Copy)]
pub struct InverseDynamics {
    /// Generalized force of each joint, N m (order q2, q3, q5, q7, q9).
    pub torque: [f64; 5],
    /// Servo power τ_j q̇_j, W.
    pub power: [f64; 5],
    /// Angular acceleration of S, S coordinates, rad/s².
    pub base_ang_acc: Vector3<f64>,
}

#[inline]
fn rot_x(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c)
}

#[inline]
fn rot_y(a: f64) -> Matrix3<f64> {
    let (s, c) = a.sin_cos();
    Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c)
}

/// One half of the robot: its torso, its legs and their pivot.
#[derive(Clone, Copy)]
struct Half {
    /// +1 for the front (q5 about +x_F), −1 for the back (q9 about −x_B).
    twist_sign: f64,
    torso: usize,
    legs: usize,
    /// The twist and swing joints' indices in [`ShapeMotion`].
    twist_joint: usize,
    swing_joint: usize,
}

const HALVES: [Half; 2] = [
    Half {
        twist_sign: 1.0,
        torso: FRONT,
        legs: FORE_LEGS,
        twist_joint: 2,
        swing_joint: 0,
    },
    Half {
        twist_sign: -1.0,
        torso: BACK,
        legs: HIND_LEGS,
        twist_joint: 4,
        swing_joint: 1,
    },
];

/// The back yoke's rotation from the front one's: a half turn about z.
fn back_yoke(yoke_f: Matrix3<f64>) -> Matrix3<f64> {
    Matrix3::new(-1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 1.0) * yoke_f
}

impl Half {
    /// The torso's twist axis (±x of the torso) and the legs' swing axis
    /// (−y of the torso), S coordinates.
    fn axes(&self, f: &ShapeFrame) -> (Vector3<f64>, Vector3<f64>) {
        let rot_t = &f.bodies[self.torso].rot;
        (
            self.twist_sign * rot_t.column(0).into_owned(),
            -rot_t.column(1).into_owned(),
        )
    }

    /// The legs' centre of mass from their pivot (d = −z_L), m.
    fn lever(&self, mp: &MassProperties, f: &ShapeFrame) -> Vector3<f64> {
        -mp.leg_com_m * f.bodies[self.legs].rot.column(2).into_owned()
    }

    /// The yoke's angular velocity relative to S, rad/s, at the bend rate
    /// `bend` = q̇7 (symmetric bend: ±q̇7/2 about y); of a bend acceleration
    /// q̈7, its derivative, rad/s².
    fn yoke_rate(&self, bend: f64) -> Vector3<f64> {
        let nu_f = 0.5 * bend * Vector3::y();
        if self.twist_sign > 0.0 {
            nu_f
        } else {
            -nu_f
        }
    }

    /// Poses and inertias of this half at joint angles `q`.
    fn place(&self, mp: &MassProperties, f: &mut ShapeFrame, yoke: Matrix3<f64>, q: &[f64; 5]) {
        let rot_t = yoke * rot_x(self.twist_sign * q[self.twist_joint]);
        let x_t = rot_t.column(0).into_owned();
        let z_t = rot_t.column(2).into_owned();
        // Legs: swing −q about the torso's y through the pivot, so d = −z_L.
        let rot_l = rot_t * rot_y(-q[self.swing_joint]);
        let pivot =
            (mp.torso_length - mp.leg_radius) * x_t - (mp.torso_radius + mp.leg_radius) * z_t;
        let inertia = |rot: &Matrix3<f64>, i: usize| {
            rot * Matrix3::from_diagonal(&mp.inertia_body[i]) * rot.transpose()
        };
        let torso = &mut f.bodies[self.torso];
        torso.rot = rot_t;
        torso.com = 0.5 * mp.torso_length * x_t;
        torso.inertia = inertia(&rot_t, self.torso);
        let legs = &mut f.bodies[self.legs];
        legs.rot = rot_l;
        legs.com = pivot + -mp.leg_com_m * rot_l.column(2).into_owned();
        legs.inertia = inertia(&rot_l, self.legs);
        f.pivots[self.torso] = pivot;
    }

    /// Velocities of this half relative to S at joint rates `qd`.
    fn move_at(&self, mp: &MassProperties, f: &mut ShapeFrame, qd: &[f64; 5]) {
        let (axis_t, axis_l) = self.axes(f);
        let lever = self.lever(mp, f);
        let pivot = f.pivots[self.torso];
        let nu_t = self.yoke_rate(qd[3]) + qd[self.twist_joint] * axis_t;
        let nu_l = nu_t + qd[self.swing_joint] * axis_l;
        let torso = &mut f.bodies[self.torso];
        torso.nu = nu_t;
        torso.com_vel = nu_t.cross(&torso.com);
        let legs = &mut f.bodies[self.legs];
        legs.nu = nu_l;
        legs.com_vel = nu_t.cross(&pivot) + nu_l.cross(&lever);
    }

    /// Accelerations of this half relative to S at joint rates `qd` and
    /// accelerations `qdd`.
    fn accelerate(&self, mp: &MassProperties, f: &mut ShapeFrame, qd: &[f64; 5], qdd: &[f64; 5]) {
        let (axis_t, axis_l) = self.axes(f);
        let lever = self.lever(mp, f);
        let pivot = f.pivots[self.torso];
        let nu_yoke = self.yoke_rate(qd[3]);
        let (qd_t, qdd_t) = (qd[self.twist_joint], qdd[self.twist_joint]);
        let (qd_s, qdd_s) = (qd[self.swing_joint], qdd[self.swing_joint]);
        let (nu_t, nu_l) = (f.bodies[self.torso].nu, f.bodies[self.legs].nu);
        let nu_dot_t = self.yoke_rate(qdd[3]) + qdd_t * axis_t + qd_t * nu_yoke.cross(&axis_t);
        let nu_dot_l = nu_dot_t + qdd_s * axis_l + qd_s * nu_t.cross(&axis_l);
        let torso = &mut f.bodies[self.torso];
        torso.nu_dot = nu_dot_t;
        torso.com_acc = nu_dot_t.cross(&torso.com) + nu_t.cross(&torso.com_vel);
        let acc_p = nu_dot_t.cross(&pivot) + nu_t.cross(&nu_t.cross(&pivot));
        let acc_lv = nu_dot_l.cross(&lever) + nu_l.cross(&nu_l.cross(&lever));
        let legs = &mut f.bodies[self.legs];
        legs.nu_dot = nu_dot_l;
        legs.com_acc = acc_p + acc_lv;
    }
}

impl ShapeFrame {
    /// Kinematics and momentum terms of the robot at shape motion `m`.
    pub fn new(mp: &MassProperties, m: &ShapeMotion) -> Self {
        let still = BodyKinematics {
            rot: Matrix3::identity(),
            com: Vector3::zeros(),
            com_vel: Vector3::zeros(),
            com_acc: Vector3::zeros(),
            nu: Vector3::zeros(),
            nu_dot: Vector3::zeros(),
            inertia: Matrix3::zeros(),
        };
        let mut f = ShapeFrame {
            motion: *m,
            bodies: [still; 4],
            pivots: [Vector3::zeros(); 2],
            com: Vector3::zeros(),
            com_vel: Vector3::zeros(),
            com_acc: Vector3::zeros(),
            inertia_locked: Matrix3::zeros(),
            inertia_locked_inv: Matrix3::zeros(),
            shape_momentum: Vector3::zeros(),
        };
        f.set(mp, m);
        f
    }

    /// Sets this frame to shape motion `m`, in place: [`ShapeFrame::new`]`(mp, m)`.
    pub fn set(&mut self, mp: &MassProperties, m: &ShapeMotion) {
        self.place(mp, &m.q);
        self.set_rates(mp, m);
    }

    /// Moves this frame to shape motion `m`: at the same angles only the
    /// rates and accelerations are computed again, at the same rates only the
    /// accelerations. Bit for bit [`ShapeFrame::new`]`(mp, m)`.
    pub fn move_to(&mut self, mp: &MassProperties, m: &ShapeMotion) {
        let same =
            |a: &[f64; 5], b: &[f64; 5]| a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits());
        if !same(&m.q, &self.motion.q) {
            self.set(mp, m);
        } else if same(&m.qd, &self.motion.qd) {
            self.motion.qdd = m.qdd;
            self.set_accelerations(mp);
        } else {
            self.set_rates(mp, m);
        }
    }

    /// The mass-weighted mean of a vector of each body's: its centre of mass,
    /// or that point's velocity or acceleration.
    fn mass_mean(
        &self,
        mp: &MassProperties,
        of: impl Fn(&BodyKinematics) -> Vector3<f64>,
    ) -> Vector3<f64> {
        let mut sum = Vector3::zeros();
        for (b, &mass) in self.bodies.iter().zip(&mp.mass) {
            sum += mass * of(b);
        }
        sum / mp.total_mass
    }

    /// The poses, the centre of mass and the locked inertia at angles `q`.
    fn place(&mut self, mp: &MassProperties, q: &[f64; 5]) {
        // Symmetric bend: each yoke turns by q7/2.
        let yoke_f = rot_y(0.5 * q[3]);
        HALVES[0].place(mp, self, yoke_f, q);
        HALVES[1].place(mp, self, back_yoke(yoke_f), q);
        self.com = self.mass_mean(mp, |b| b.com);
        let mut inertia_locked = Matrix3::zeros();
        for (b, &mass) in self.bodies.iter().zip(&mp.mass) {
            let rho = b.com - self.com;
            inertia_locked += b.inertia
                + mass
                    * (Matrix3::from_diagonal_element(rho.norm_squared()) - rho * rho.transpose());
        }
        self.inertia_locked = inertia_locked;
        self.inertia_locked_inv = inertia_locked
            .try_inverse()
            .expect("the locked inertia of a robot with positive masses is invertible");
    }

    /// The rates and accelerations of motion `m`, at this frame's angles.
    fn set_rates(&mut self, mp: &MassProperties, m: &ShapeMotion) {
        self.motion = *m;
        for half in &HALVES {
            half.move_at(mp, self, &m.qd);
        }
        self.com_vel = self.mass_mean(mp, |b| b.com_vel);
        let mut shape_momentum = Vector3::zeros();
        for (b, &mass) in self.bodies.iter().zip(&mp.mass) {
            let rho = b.com - self.com;
            let rho_dot = b.com_vel - self.com_vel;
            shape_momentum += mass * rho.cross(&rho_dot) + b.inertia * b.nu;
        }
        self.shape_momentum = shape_momentum;
        self.set_accelerations(mp);
    }

    /// The accelerations of `self.motion`, at this frame's angles and rates.
    fn set_accelerations(&mut self, mp: &MassProperties) {
        let m = self.motion;
        for half in &HALVES {
            half.accelerate(mp, self, &m.qd, &m.qdd);
        }
        self.com_acc = self.mass_mean(mp, |b| b.com_acc);
    }

    /// Angular velocity of S (S coordinates) for total angular momentum `l_s`
    /// about the centre of mass (S coordinates).
    #[inline]
    pub fn base_angular_velocity(&self, l_s: &Vector3<f64>) -> Vector3<f64> {
        self.inertia_locked_inv * (l_s - self.shape_momentum)
    }

    /// Angular velocity of body `i` in the inertial frame, S coordinates.
    #[inline]
    pub fn body_angular_velocity(&self, i: usize, omega: &Vector3<f64>) -> Vector3<f64> {
        omega + self.bodies[i].nu
    }

    /// Velocity of body `i`'s centre of mass relative to the robot's centre of
    /// mass, inertial, S coordinates.
    #[inline]
    pub fn body_velocity(&self, i: usize, omega: &Vector3<f64>) -> Vector3<f64> {
        let b = &self.bodies[i];
        let rho = b.com - self.com;
        b.com_vel - self.com_vel + omega.cross(&rho)
    }

    /// Kinetic energy in the centre-of-mass frame, J.
    pub fn kinetic_energy(&self, mp: &MassProperties, omega: &Vector3<f64>) -> f64 {
        (0..4)
            .map(|i| {
                let v = self.body_velocity(i, omega);
                let w = self.body_angular_velocity(i, omega);
                0.5 * (mp.mass[i] * v.norm_squared() + w.dot(&(self.bodies[i].inertia * w)))
            })
            .sum()
    }

    /// Total angular momentum about the centre of mass, S coordinates, summed body
    /// by body from their velocities (a check on `I_lock ω + h`).
    pub fn angular_momentum(&self, mp: &MassProperties, omega: &Vector3<f64>) -> Vector3<f64> {
        (0..4)
            .map(|i| {
                let rho = self.bodies[i].com - self.com;
                mp.mass[i] * rho.cross(&self.body_velocity(i, omega))
                    + self.bodies[i].inertia * self.body_angular_velocity(i, omega)
            })
            .sum()
    }

    /// Servo torques by inverse dynamics, for base angular velocity `omega`.
    pub fn inverse_dynamics(&self, mp: &MassProperties, omega: &Vector3<f64>) -> InverseDynamics {
        // Inertial accelerations with ω̇ = 0 first; dL/dt is affine in ω̇ with
        // slope I_lock, which fixes ω̇.
        let mut acc0 = [Vector3::zeros(); 4];
        let mut ang_acc0 = [Vector3::zeros(); 4];
        let mut rho = [Vector3::zeros(); 4];
        // The gyroscopic moment Ω × (I Ω) of each body.
        let mut gyro = [Vector3::zeros(); 4];
        let mut dl0 = Vector3::zeros();
        for (i, b) in self.bodies.iter().enumerate() {
            rho[i] = b.com - self.com;
            let rho_dot = b.com_vel - self.com_vel;
            let vel = rho_dot + omega.cross(&rho[i]);
            acc0[i] = b.com_acc - self.com_acc + omega.cross(&rho_dot) + omega.cross(&vel);
            let big_omega = omega + b.nu;
            ang_acc0[i] = b.nu_dot + omega.cross(&b.nu);
            gyro[i] = big_omega.cross(&(b.inertia * big_omega));
            dl0 += mp.mass[i] * rho[i].cross(&acc0[i]) + b.inertia * ang_acc0[i] + gyro[i];
        }
        let omega_dot = -(self.inertia_locked_inv * dl0);
        let mut force = [Vector3::zeros(); 4];
        let mut moment = [Vector3::zeros(); 4];
        for (i, b) in self.bodies.iter().enumerate() {
            force[i] = mp.mass[i] * (acc0[i] + omega_dot.cross(&rho[i]));
            moment[i] = b.inertia * (ang_acc0[i] + omega_dot) + gyro[i];
        }
        // Moments about O needed by each half (torso + legs).
        let about_o = |i: usize| self.bodies[i].com.cross(&force[i]) + moment[i];
        let m_front = about_o(FRONT) + about_o(FORE_LEGS);
        let m_back = about_o(BACK) + about_o(HIND_LEGS);
        let about_pivot =
            |i: usize, p: &Vector3<f64>| (self.bodies[i].com - p).cross(&force[i]) + moment[i];
        let rf = &self.bodies[FRONT].rot;
        let rb = &self.bodies[BACK].rot;
        let y_s = Vector3::y();
        let torque = [
            -rf.column(1).dot(&about_pivot(FORE_LEGS, &self.pivots[0])),
            -rb.column(1).dot(&about_pivot(HIND_LEGS, &self.pivots[1])),
            rf.column(0).dot(&m_front),
            0.5 * y_s.dot(&(m_front - m_back)),
            -rb.column(0).dot(&m_back),
        ];
        let qd = self.motion.qd;
        InverseDynamics {
            torque,
            power: std::array::from_fn(|j| torque[j] * qd[j]),
            base_ang_acc: omega_dot,
        }
    }
}

/// The front half's exact moments of inertia, kg m², at swing β (both legs) and
/// a 60° bend: I_s about its own axis through O, and I about the line through
/// both halves' centres of mass (legs included). The paper's eqs. (14) and (15).
pub fn half_inertias(model: &RobotModel, beta_rad: f64) -> (f64, f64) {
    let mp = MassProperties::new(model);
    let f = ShapeFrame::new(
        &mp,
        &ShapeMotion {
            q: [beta_rad, beta_rad, 0.0, 60f64.to_radians(), 0.0],
            ..Default::default()
        },
    );
    let about = |point: Vector3<f64>, axis: Vector3<f64>| -> f64 {
        [FRONT, FORE_LEGS]
            .iter()
            .map(|&i| {
                let b = &f.bodies[i];
                let r = b.com - point;
                let perp = r - axis * axis.dot(&r);
                axis.dot(&(b.inertia * axis)) + mp.mass[i] * perp.norm_squared()
            })
            .sum()
    };
    let g = |a: usize, b: usize| {
        (mp.mass[a] * f.bodies[a].com + mp.mass[b] * f.bodies[b].com) / (mp.mass[a] + mp.mass[b])
    };
    let (g1, g2) = (g(FRONT, FORE_LEGS), g(BACK, HIND_LEGS));
    let e_f = f.bodies[FRONT].rot.column(0).into_owned();
    (
        about(Vector3::zeros(), e_f),
        about(g1, (g1 - g2).normalize()),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(q: [f64; 5]) -> ShapeFrame {
        let mp = MassProperties::new(&RobotModel::paper());
        ShapeFrame::new(
            &mp,
            &ShapeMotion {
                q,
                ..Default::default()
            },
        )
    }

    /// Every field of a frame, as bits.
    fn bits(f: &ShapeFrame) -> Vec<u64> {
        let mut v: Vec<f64> = [f.motion.q, f.motion.qd, f.motion.qdd].concat();
        for b in &f.bodies {
            v.extend(b.rot.iter().chain(b.inertia.iter()));
            for x in [b.com, b.com_vel, b.com_acc, b.nu, b.nu_dot] {
                v.extend(x.iter());
            }
        }
        for x in [
            f.pivots[0],
            f.pivots[1],
            f.com,
            f.com_vel,
            f.com_acc,
            f.shape_momentum,
        ] {
            v.extend(x.iter());
        }
        v.extend(f.inertia_locked.iter().chain(f.inertia_locked_inv.iter()));
        v.iter().map(|x| x.to_bits()).collect()
    }

    #[test]
    fn a_frame_moved_to_a_motion_is_the_new_frame_bit_for_bit() {
        let mp = MassProperties::new(&RobotModel::paper());
        let from = ShapeMotion {
            q: [0.3, -0.4, 0.5, 1.0, -0.6],
            qd: [2.0, -1.0, 3.0, 0.5, -4.0],
            qdd: [10.0, 20.0, -30.0, 5.0, 0.0],
        };
        let new_accels = ShapeMotion {
            qdd: [-10.0, 0.0, 30.0, -5.0, 40.0],
            ..from
        };
        let new_rates = ShapeMotion {
            qd: [2.0, -1.0, 3.5, 0.5, -4.0],
            ..new_accels
        };
        let new_angles = ShapeMotion {
            q: [0.3, -0.4, 0.5, 1.1, -0.6],
            ..new_rates
        };
        for to in [new_accels, new_rates, new_angles, from] {
            let mut f = ShapeFrame::new(&mp, &from);
            f.move_to(&mp, &to);
            assert_eq!(bits(&f), bits(&ShapeFrame::new(&mp, &to)), "{to:?}");
        }
        // A changed acceleration moves the accelerations, and only them.
        let (a, b) = (
            ShapeFrame::new(&mp, &from),
            ShapeFrame::new(&mp, &new_accels),
        );
        assert_ne!(a.com_acc, b.com_acc);
        assert_eq!(a.shape_momentum, b.shape_momentum);
    }

    #[test]
    fn geometry_matches_the_contract() {
        let q7: f64 = 1.0;
        let f = frame([0.3, 0.4, 0.5, q7, 0.6]);
        let e_f = Vector3::new((q7 / 2.0).cos(), 0.0, -(q7 / 2.0).sin());
        let e_b = Vector3::new(-(q7 / 2.0).cos(), 0.0, -(q7 / 2.0).sin());
        assert!((f.bodies[FRONT].rot.column(0) - e_f).norm() < 1e-15);
        assert!((f.bodies[BACK].rot.column(0) - e_b).norm() < 1e-15);
        assert!((f.bodies[FRONT].com - 0.075 * e_f).norm() < 1e-15);
        // Straight, untwisted, legs extended: the fore-leg pivot is at the
        // shoulder under the belly, the legs' centre 5 cm below it.
        let f = frame([0.0; 5]);
        let p = f.pivots[0];
        assert!((p - Vector3::new(0.135, 0.0, -0.055)).norm() < 1e-15);
        assert!((f.bodies[FORE_LEGS].com - Vector3::new(0.135, 0.0, -0.105)).norm() < 1e-15);
        // Legs retracted (90°): along the torso toward the head.
        let f = frame([std::f64::consts::FRAC_PI_2, 0.0, 0.0, 0.0, 0.0]);
        assert!((f.bodies[FORE_LEGS].com - Vector3::new(0.185, 0.0, -0.055)).norm() < 1e-15);
        // Positive twists roll both halves the same way about the forward axis.
        let f = frame([0.0, 0.0, 0.3, 0.0, 0.3]);
        let zf = f.bodies[FRONT].rot.column(2).into_owned();
        let zb = f.bodies[BACK].rot.column(2).into_owned();
        assert!((zf - zb).norm() < 1e-15, "{zf} vs {zb}");
        assert!(zf.y < 0.0, "positive roll about +x tips the back toward -y");
    }
}

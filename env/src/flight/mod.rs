//! The flight: exact free-fall dynamics of the robot from release to touch-down.
//!
//! * The shape q(t) follows the servo model exactly ([`crate::servo`]): it is
//!   piecewise quadratic in t, and every phase end is a step boundary.
//! * The attitude R of the shape frame S follows ω = I_lock⁻¹(Rᵀ L − h), L the
//!   (constant) world angular momentum about the centre of mass, integrated by
//!   classical RK4 on the unit quaternion (renormalised after each step) with
//!   steps of at most [`FlightConfig::max_step_s`] inside each phase.
//! * The centre of mass is ballistic.
//! * Servo work: the power τ_j q̇_j of each joint, from inverse dynamics, is
//!   integrated with the same RK4 stages, signed and in absolute value (the model's
//!   E: none recovered).
//! * Touch-down: the first moment the lowest point of any body's cylinders reaches
//!   z = 0, located by the Illinois method on the RK4 step to 1e-10 s.
//!
//! Frames: world z up, gravity (0, 0, −9.81). The attitude is the rotation taking
//! S axes into world axes.
//!
//! This module holds the integrator; `touchdown` finds the touch-down inside a
//! step, and `state` reads the committed state (poses, gyro, momentum, tilts).

use crate::dynamics::{MassProperties, ShapeFrame, ShapeMotion, FRONT};
use crate::metrics::{belly_normal, FlipTracker};
use crate::model::RobotModel;
use crate::servo::{JointState, Phase};
use nalgebra::{Quaternion, UnitQuaternion, Vector3};

mod state;
mod touchdown;

pub use touchdown::{TouchDown, CROSSBAR_RADIUS_M};

/// Gravity, m/s² (world z up).
pub const GRAVITY: f64 = 9.81;

/// Names of the five servo joints, in the order used everywhere.
pub const JOINT_NAMES: [&str; 5] = ["servo2", "servo3", "servo5", "servo7", "servo9"];

/// The release state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Release {
    /// Attitude of S (rotation taking S axes into world axes).
    pub attitude: UnitQuaternion<f64>,
    /// Shape (q2, q3, q5, q7, q9), rad.
    pub shape_rad: [f64; 5],
    /// Angular velocity of the robot, held rigid at release, world frame, rad/s.
    /// Zero means zero angular momentum.
    pub spin_rad_s: Vector3<f64>,
    /// Height of the centre of mass above the ground, m.
    pub com_height_m: f64,
    /// Velocity of the centre of mass, m/s.
    pub com_velocity_m_s: Vector3<f64>,
}

impl Release {
    /// The mirror image through S's x-z plane (the robot is symmetric about
    /// it): world y and every twist reversed. Roll 180° + φ becomes 180° − φ,
    /// pitch is kept, and the spin, an axial vector, becomes (−x, y, −z).
    pub fn mirrored(&self) -> Self {
        let m = nalgebra::Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, 1.0));
        let r = m * self.attitude.to_rotation_matrix().into_inner() * m;
        let [q2, q3, q5, q7, q9] = self.shape_rad;
        let w = self.spin_rad_s;
        let v = self.com_velocity_m_s;
        Release {
            attitude: UnitQuaternion::from_matrix(&r),
            shape_rad: [q2, q3, -q5, q7, -q9],
            spin_rad_s: Vector3::new(-w.x, w.y, -w.z),
            com_height_m: self.com_height_m,
            com_velocity_m_s: Vector3::new(v.x, -v.y, v.z),
        }
    }

    /// The model's release: at rest, belly up (S turned 180° about world x),
    /// q = (0, 0, 0, 60°, 0), centre of mass 2 m above the ground.
    pub fn paper() -> Self {
        Release {
            attitude: UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI),
            shape_rad: [0.0, 0.0, 0.0, 60f64.to_radians(), 0.0],
            spin_rad_s: Vector3::zeros(),
            com_height_m: 2.0,
            com_velocity_m_s: Vector3::zeros(),
        }
    }
}

impl Default for Release {
    fn default() -> Self {
        Self::paper()
    }
}

/// Integration settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlightConfig {
    /// Largest RK4 step inside a servo phase, s.
    pub max_step_s: f64,
    /// Whether there is a ground at z = 0 (false: free fall, no touch-down).
    pub ground: bool,
    /// Gravity, m/s², along world −z.
    pub gravity_m_s2: f64,
}

impl Default for FlightConfig {
    fn default() -> Self {
        FlightConfig {
            max_step_s: DEFAULT_MAX_STEP_S,
            ground: true,
            gravity_m_s2: GRAVITY,
        }
    }
}

/// Default RK4 step, s: converges the paper schedule's flip to about 3e-6° and
/// E to 2e-6 relative (see the `release` benchmark and `tests/physics.rs`).
pub const DEFAULT_MAX_STEP_S: f64 = 5e-3;
/// The largest RK4 step allowed, s: the flip angle is unwrapped from the
/// attitude at every step, which needs samples at most 10 ms apart.
pub const MAX_STEP_S: f64 = 1e-2;
/// The smallest RK4 step allowed, s: the flip has converged to 1e-10° at
/// 0.5 ms (`docs/solver.md`); below 10 µs a flight only costs time.
pub const MIN_STEP_S: f64 = 1e-5;

fn step_ok(max_step_s: f64) -> bool {
    (MIN_STEP_S..=MAX_STEP_S).contains(&max_step_s)
}

/// Why a release or command was refused.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum FlightError {
    #[error("invalid robot model: {0}")]
    Model(#[from] crate::model::ModelError),
    #[error("release: {0}")]
    Release(String),
    #[error("servo command {index} ({name}) is not finite: {value}")]
    NonFiniteCommand {
        index: usize,
        name: &'static str,
        value: f64,
    },
    #[error("max_step_s = {} s must be in [{MIN_STEP_S:e}, {MAX_STEP_S}]: the flip is unwrapped from samples at most 10 ms apart, and a smaller step only costs time", crate::model::readable(*.0))]
    Step(f64),
}

/// Servo work, J.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Energy {
    /// ∫|τ_j q̇_j| dt per joint (order q2, q3, q5, q7, q9).
    pub per_joint_j: [f64; 5],
    /// ∫τ_j q̇_j dt per joint, signed.
    pub signed_per_joint_j: [f64; 5],
}

impl Energy {
    /// E: the total mechanical work of the servos, none recovered.
    pub fn total_j(&self) -> f64 {
        self.per_joint_j.iter().sum()
    }
    /// W1: twist servos 5 and 9.
    pub fn w1_j(&self) -> f64 {
        self.per_joint_j[2] + self.per_joint_j[4]
    }
    /// W2: leg servos 2 and 3.
    pub fn w2_j(&self) -> f64 {
        self.per_joint_j[0] + self.per_joint_j[1]
    }
    /// W7: waist servo 7.
    pub fn w7_j(&self) -> f64 {
        self.per_joint_j[3]
    }
    /// Signed work of all servos: equals the change of kinetic energy.
    pub fn signed_total_j(&self) -> f64 {
        self.signed_per_joint_j.iter().sum()
    }
}

/// The figures of docs/model.md for the flight so far.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlightSummary {
    pub flip_deg: f64,
    pub tilt_front_deg: f64,
    pub tilt_back_deg: f64,
    pub energy: Energy,
    /// Largest |L| seen at the step ends, kg m²/s.
    pub max_angular_momentum: f64,
    pub t_end_s: f64,
    pub joints_rad: [f64; 5],
    /// Joint rates at the end (q2, q3, q5, q7, q9), rad/s, joint side.
    pub joint_rates_rad_s: [f64; 5],
    /// Kinetic energy in the centre-of-mass frame at the end, J: what the
    /// servos must absorb after touch-down besides the fall.
    pub internal_kinetic_energy_j: f64,
    pub front_quat_wxyz: [f64; 4],
    pub touchdown: Option<TouchDown>,
    /// Legs within 10° of extended and waist within 10° of straight.
    pub landing_ready: bool,
}

impl FlightSummary {
    /// Upright within `tilt_deg` (both halves) and landing-ready: the model's success.
    pub fn success(&self, tilt_deg: f64) -> bool {
        self.landing_ready && self.tilt_front_deg <= tilt_deg && self.tilt_back_deg <= tilt_deg
    }
}

/// One flight in progress.
#[derive(Debug, Clone)]
pub struct Flight {
    model: RobotModel,
    mp: MassProperties,
    ranges: [[f64; 2]; 5],
    rate_limits: [f64; 5],
    gears: [f64; 5],
    accel_limits: [f64; 5],
    cfg: FlightConfig,
    time: f64,
    attitude: Quaternion<f64>,
    joints: [JointState; 5],
    /// Commanded joint rates (joint side, clipped), rad/s.
    command: [f64; 5],
    /// Current shape frame (at `time`, with the current phase's accelerations).
    shape: ShapeFrame,
    /// A step's middle and end frames, set in place each step.
    scratch: [ShapeFrame; 2],
    angular_momentum: Vector3<f64>,
    l_is_zero: bool,
    com0: Vector3<f64>,
    vcom0: Vector3<f64>,
    energy: Energy,
    flip: FlipTracker,
    max_l: f64,
    touchdown: Option<TouchDown>,
    kinetic_energy0: f64,
    /// How far into the current phase segment the committed state is, s.
    elapsed_in_segment: f64,
}

/// Result of one RK4 step.
struct StepResult {
    attitude: Quaternion<f64>,
    work_abs: [f64; 5],
    work_signed: [f64; 5],
    /// The servo power at the step's end, W (exact at the end when L = 0).
    power_end: [f64; 5],
}

impl Flight {
    /// Start a flight at `release`.
    pub fn new(
        model: &RobotModel,
        release: &Release,
        cfg: FlightConfig,
    ) -> Result<Self, FlightError> {
        model.validate()?;
        if !step_ok(cfg.max_step_s) {
            return Err(FlightError::Step(cfg.max_step_s));
        }
        if !cfg.gravity_m_s2.is_finite() {
            return Err(FlightError::Release("gravity_m_s2 must be finite".into()));
        }
        let ranges = model.joint_ranges();
        for (j, &q) in release.shape_rad.iter().enumerate() {
            let [lo, hi] = ranges[j];
            if !q.is_finite() || q < lo || q > hi {
                return Err(FlightError::Release(format!(
                    "joint {} = {q} rad is outside [{lo}, {hi}]",
                    JOINT_NAMES[j]
                )));
            }
        }
        let finite3 = |v: &Vector3<f64>| v.iter().all(|x| x.is_finite());
        if !finite3(&release.spin_rad_s) || !finite3(&release.com_velocity_m_s) {
            return Err(FlightError::Release(
                "spin and velocity must be finite".into(),
            ));
        }
        if !release.com_height_m.is_finite() {
            return Err(FlightError::Release("com_height_m must be finite".into()));
        }
        let mp = MassProperties::new(model);
        let motion = ShapeMotion {
            q: release.shape_rad,
            ..Default::default()
        };
        let shape = ShapeFrame::new(&mp, &motion);
        let rot = release.attitude.to_rotation_matrix().into_inner();
        // L = R I_lock Rᵀ ω_world for a rigid spin at release.
        let angular_momentum = rot * shape.inertia_locked * rot.transpose() * release.spin_rad_s;
        let omega_s = shape.base_angular_velocity(&(rot.transpose() * angular_momentum));
        let kinetic_energy0 = shape.kinetic_energy(&mp, &omega_s);
        let front = rot * shape.bodies[FRONT].rot;
        let flight = Flight {
            model: *model,
            mp,
            ranges,
            rate_limits: model.joint_rate_limits(),
            gears: model.gear_ratios(),
            accel_limits: model.servos.accel_limit_rad_s2,
            cfg,
            time: 0.0,
            attitude: *release.attitude.quaternion(),
            joints: std::array::from_fn(|j| JointState {
                angle: release.shape_rad[j],
                rate: 0.0,
            }),
            command: [0.0; 5],
            shape,
            scratch: [shape; 2],
            angular_momentum,
            l_is_zero: angular_momentum == Vector3::zeros(),
            com0: Vector3::new(0.0, 0.0, release.com_height_m),
            vcom0: release.com_velocity_m_s,
            energy: Energy::default(),
            flip: FlipTracker::new(&belly_normal(&front)),
            max_l: angular_momentum.norm(),
            touchdown: None,
            kinetic_energy0,
            elapsed_in_segment: 0.0,
        };
        if cfg.ground {
            let (z, _) = flight.lowest_point(&flight.attitude, &flight.shape, 0.0);
            if z <= 0.0 {
                return Err(FlightError::Release(format!(
                    "the robot starts {:.4} m below the ground: raise com_height_m",
                    -z
                )));
            }
        }
        Ok(flight)
    }

    /// The robot model.
    pub fn model(&self) -> &RobotModel {
        &self.model
    }

    /// Mass properties.
    pub fn mass_properties(&self) -> &MassProperties {
        &self.mp
    }

    /// Command the five servos, rad/s at the servo side (order 2, 3, 5, 7, 9).
    /// Rates beyond a servo's limit are clipped; returns which ones were.
    /// A non-finite command is refused and the flight is left untouched.
    pub fn set_servo_rates(&mut self, servo_rates: &[f64; 5]) -> Result<[bool; 5], FlightError> {
        for (j, &v) in servo_rates.iter().enumerate() {
            if !v.is_finite() {
                return Err(FlightError::NonFiniteCommand {
                    index: j,
                    name: JOINT_NAMES[j],
                    value: v,
                });
            }
        }
        let mut clipped = [false; 5];
        for j in 0..5 {
            let joint = servo_rates[j] / self.gears[j];
            let lim = self.rate_limits[j];
            clipped[j] = joint.abs() > lim;
            self.command[j] = joint.clamp(-lim, lim);
        }
        Ok(clipped)
    }

    /// Change the largest RK4 step from here on, s.
    pub fn set_max_step(&mut self, max_step_s: f64) -> Result<(), FlightError> {
        if !step_ok(max_step_s) {
            return Err(FlightError::Step(max_step_s));
        }
        self.cfg.max_step_s = max_step_s;
        Ok(())
    }

    /// Whether this flight has a ground at z = 0.
    pub fn has_ground(&self) -> bool {
        self.cfg.ground
    }

    /// Gravity of this flight, m/s², along world −z.
    pub fn gravity_m_s2(&self) -> f64 {
        self.cfg.gravity_m_s2
    }

    /// The commanded joint rates (joint side), rad/s.
    pub fn joint_commands(&self) -> [f64; 5] {
        self.command
    }

    /// Advance by `duration` s under the current command, or until touch-down.
    /// Returns true if the robot has touched down.
    pub fn advance(&mut self, duration: f64) -> bool {
        let t_end = self.time + duration;
        let mut guard = 0usize;
        while self.touchdown.is_none() && t_end - self.time > 1e-13 {
            guard += 1;
            let phases: [Phase; 5] = std::array::from_fn(|j| {
                self.joints[j].phase(self.command[j], self.ranges[j], self.accel_limits[j])
            });
            assert!(
                guard < 1_000_000,
                "servo phases do not advance: joints {:?}, commands {:?}, ranges {:?}, phases {:?}",
                self.joints,
                self.command,
                self.ranges,
                phases
            );
            let remaining = t_end - self.time;
            let seg = phases.iter().map(|p| p.duration).fold(remaining, f64::min);
            let accel: [f64; 5] = std::array::from_fn(|j| phases[j].accel);
            let start = self.joints;
            // The phase's accelerations hold from here on; the angles, and
            // often the rates, are the last step's end.
            self.shape
                .move_to(&self.mp, &Self::motion_at(&start, &accel, 0.0));
            if seg > 0.0 {
                self.integrate_segment(&start, &accel, seg);
            }
            if self.touchdown.is_some() {
                let tau = self.elapsed_in_segment;
                self.joints = std::array::from_fn(|j| start[j].after(accel[j], tau));
                return true;
            }
            self.joints = std::array::from_fn(|j| {
                if phases[j].duration <= seg * (1.0 + 1e-12) + 1e-15 {
                    start[j].finish(&phases[j], self.command[j], self.ranges[j])
                } else {
                    start[j].after(accel[j], seg)
                }
            });
            // `self.shape` is the last step's end: the next phase's start
            // recomputes it with the new accelerations.
        }
        self.touchdown.is_some()
    }

    /// The shape frame `tau` s into a phase that started at `start` with `accel`.
    fn shape_at(&self, start: &[JointState; 5], accel: &[f64; 5], tau: f64) -> ShapeFrame {
        ShapeFrame::new(&self.mp, &Self::motion_at(start, accel, tau))
    }

    /// The shape motion `tau` s into a phase that started at `start` with `accel`.
    fn motion_at(start: &[JointState; 5], accel: &[f64; 5], tau: f64) -> ShapeMotion {
        let mut m = ShapeMotion::default();
        for j in 0..5 {
            let s = start[j].after(accel[j], tau);
            m.q[j] = s.angle;
            m.qd[j] = s.rate;
            m.qdd[j] = accel[j];
        }
        m
    }

    /// Integrate one phase segment of length `seg` in equal RK4 steps.
    fn integrate_segment(&mut self, start: &[JointState; 5], accel: &[f64; 5], seg: f64) {
        let n = ((seg / self.cfg.max_step_s) * (1.0 - 1e-12))
            .ceil()
            .max(1.0) as usize;
        let h = seg / n as f64;
        let t_seg = self.time;
        self.elapsed_in_segment = 0.0;
        // `self.shape` is each step's start: the segment's, then the last end.
        // With L = 0, ω depends on the shape alone, so a step's last power
        // is the next one's first.
        let mut p_start = None;
        for k in 0..n {
            let tau0 = k as f64 * h;
            let [mid, end] = &mut self.scratch;
            mid.set(&self.mp, &Self::motion_at(start, accel, tau0 + 0.5 * h));
            end.set(&self.mp, &Self::motion_at(start, accel, tau0 + h));
            let [mid, end] = &self.scratch;
            let step = self.rk4(&self.attitude, &self.shape, mid, end, h, p_start);
            if self.cfg.ground {
                let t1 = t_seg + tau0 + h;
                let (z, _) = self.lowest_point(&step.attitude, end, t1);
                if z <= 0.0 {
                    let shape0 = self.shape;
                    self.locate_touchdown(start, accel, &shape0, t_seg, tau0, h);
                    return;
                }
            }
            p_start = self.l_is_zero.then_some(step.power_end);
            self.shape = self.scratch[1];
            self.commit(step, t_seg + tau0 + h);
            self.elapsed_in_segment = tau0 + h;
        }
    }

    /// Takes a step that ends at `time` in the frame `self.shape`.
    fn commit(&mut self, step: StepResult, time: f64) {
        self.attitude = step.attitude;
        for j in 0..5 {
            self.energy.per_joint_j[j] += step.work_abs[j];
            self.energy.signed_per_joint_j[j] += step.work_signed[j];
        }
        self.time = time;
        let rot = UnitQuaternion::new_unchecked(self.attitude)
            .to_rotation_matrix()
            .into_inner();
        self.flip
            .sample(&belly_normal(&(rot * self.shape.bodies[FRONT].rot)));
        let omega = self.omega(&self.attitude, &self.shape);
        let l = self.shape.angular_momentum(&self.mp, &omega);
        self.max_l = self.max_l.max(l.norm());
    }

    /// Angular velocity of S at an attitude (any nonzero quaternion) and shape.
    #[inline]
    fn omega(&self, attitude: &Quaternion<f64>, shape: &ShapeFrame) -> Vector3<f64> {
        if self.l_is_zero {
            shape.base_angular_velocity(&Vector3::zeros())
        } else {
            let u = UnitQuaternion::new_normalize(*attitude);
            shape.base_angular_velocity(&u.inverse_transform_vector(&self.angular_momentum))
        }
    }

    /// One classical RK4 step of the attitude and the servo work over `h`.
    /// `p_start`, when given, is the servo power at `s0` (W), known already.
    fn rk4(
        &self,
        q0: &Quaternion<f64>,
        s0: &ShapeFrame,
        s_mid: &ShapeFrame,
        s1: &ShapeFrame,
        h: f64,
        p_start: Option<[f64; 5]>,
    ) -> StepResult {
        let deriv = |q: &Quaternion<f64>, w: &Vector3<f64>| q * Quaternion::from_imag(*w) * 0.5;
        let w1 = self.omega(q0, s0);
        let k1 = deriv(q0, &w1);
        let q2 = q0 + k1 * (0.5 * h);
        let w2 = self.omega(&q2, s_mid);
        let k2 = deriv(&q2, &w2);
        let q3 = q0 + k2 * (0.5 * h);
        let w3 = self.omega(&q3, s_mid);
        let k3 = deriv(&q3, &w3);
        let q4 = q0 + k3 * h;
        let w4 = self.omega(&q4, s1);
        let k4 = deriv(&q4, &w4);
        let q = (q0 + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0)).normalize();
        let p1 = p_start.unwrap_or_else(|| s0.inverse_dynamics(&self.mp, &w1).power);
        let p2 = s_mid.inverse_dynamics(&self.mp, &w2).power;
        let p3 = if self.l_is_zero {
            p2
        } else {
            s_mid.inverse_dynamics(&self.mp, &w3).power
        };
        let p4 = s1.inverse_dynamics(&self.mp, &w4).power;
        let mut work_abs = [0.0; 5];
        let mut work_signed = [0.0; 5];
        for j in 0..5 {
            work_signed[j] = h / 6.0 * (p1[j] + 2.0 * p2[j] + 2.0 * p3[j] + p4[j]);
            work_abs[j] = h * abs_integral_quadratic(p1[j], 0.5 * (p2[j] + p3[j]), p4[j]);
        }
        StepResult {
            attitude: q,
            work_abs,
            work_signed,
            power_end: p4,
        }
    }

    /// World position of the centre of mass at time t, m.
    pub fn com_position_at(&self, t: f64) -> Vector3<f64> {
        self.com0 + self.vcom0 * t - Vector3::new(0.0, 0.0, 0.5 * self.cfg.gravity_m_s2 * t * t)
    }

    /// World velocity of the centre of mass at time t, m/s (ballistic).
    pub fn com_velocity_at(&self, t: f64) -> Vector3<f64> {
        self.vcom0 - Vector3::new(0.0, 0.0, self.cfg.gravity_m_s2 * t)
    }
}

/// ∫₀¹ |P(s)| ds for the quadratic P through (0, a), (½, b), (1, c).
///
/// Where P keeps its sign this is Simpson's rule (the RK4 weights); where the
/// servo power changes sign inside a step, the kink is placed at the
/// quadratic's root instead of being smeared over the step.
pub fn abs_integral_quadratic(a: f64, b: f64, c: f64) -> f64 {
    if (a >= 0.0 && b >= 0.0 && c >= 0.0) || (a <= 0.0 && b <= 0.0 && c <= 0.0) {
        return (a + 4.0 * b + c).abs() / 6.0;
    }
    // P(s) = a + p s + r s².
    let p = -3.0 * a + 4.0 * b - c;
    let r = 2.0 * a - 4.0 * b + 2.0 * c;
    let antideriv = |s: f64| a * s + 0.5 * p * s * s + r * s * s * s / 3.0;
    let mut roots = [0.0f64; 2];
    let mut n = 0;
    if r.abs() < 1e-300 {
        if p != 0.0 {
            roots[0] = -a / p;
            n = 1;
        }
    } else {
        let disc = p * p - 4.0 * r * a;
        if disc >= 0.0 {
            let sq = disc.sqrt();
            // Numerically stable pair of roots.
            let qq = -0.5 * (p + p.signum() * sq);
            let (r1, r2) = if qq != 0.0 {
                (qq / r, a / qq)
            } else {
                (0.0, 0.0)
            };
            roots = [r1.min(r2), r1.max(r2)];
            n = 2;
        }
    }
    let mut total = 0.0;
    let mut last = 0.0;
    for &x in roots.iter().take(n) {
        if x > last && x < 1.0 {
            total += (antideriv(x) - antideriv(last)).abs();
            last = x;
        }
    }
    total + (antideriv(1.0) - antideriv(last)).abs()
}

#[cfg(test)]
mod tests {
    use super::abs_integral_quadratic;

    #[test]
    fn abs_integral_of_quadratics() {
        // Same sign: Simpson.
        assert!((abs_integral_quadratic(1.0, 2.0, 3.0) - 2.0).abs() < 1e-15);
        // Linear through zero at ½: P = 2s − 1, ∫|P| = ½.
        assert!((abs_integral_quadratic(-1.0, 0.0, 1.0) - 0.5).abs() < 1e-15);
        // P = s² − ¼ (root at ½): ∫|P| = 1/4.
        let v = abs_integral_quadratic(-0.25, 0.0, 0.75);
        assert!((v - 0.25).abs() < 1e-15, "{v}");
    }
}

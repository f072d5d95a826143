//! # landing: rapier3d after touch-down
//!
//! [`Landing`] takes over the exact flight's state at touch-down as a
//! [`RapierRobot`] on a ground with friction, and simulates the impact and
//! what follows, with the servos as torque-limited controllers.
//!
//! ## Servos during the landing
//! Each servo is a torque-limited PD controller on its joint, `τ = clamp(k
//! (q_ref − q) + c (q̇_ref − q̇), ±τ_max)`, with `q_ref` the servo model of
//! `docs/model.md` (rate command, acceleration and joint limits, [`crate::servo`])
//! run on from the touch-down state. The torque is applied as an equal and
//! opposite pair on the joint's two bodies, evaluated at the end-of-step state
//! predicted with the joint's inverse inertia (a "stable PD": with the yokes'
//! small inertia an explicit PD would ring up at any step rapier can afford).
//! The torque is ours rather than rapier's motor's because rapier does not
//! write back multibody motor impulses (its `unit_multibody_joint.rs`: "we
//! don't support impulse writeback for internal constraints yet"), and its
//! soft motors integrate positions with a different velocity than they leave
//! in the state: with our own torque the servo work after touch-down is exact
//! (`tests/landing.rs` checks it against the kinetic energy), and the joint
//! slip (how far the impact forced a joint off `q_ref`) is what a real,
//! finite-torque servo gives way by.

use crate::dynamics::{BACK, BODY_NAMES, FORE_LEGS, FRONT, HIND_LEGS};
use crate::flight::Flight;
use crate::rapier_robot::{RapierRobot, RapierRobotConfig, RAPIER_FRAME_S};
use crate::sensors::ObservedState;
use crate::servo::JointState;
use nalgebra::{DMatrix, DVector, Vector3};
use serde::{Deserialize, Serialize};

pub use crate::rapier_robot::LandingError;

/// What happens to the servos after touch-down.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "snake_case")]
pub enum LandingServos {
    /// Stop at touch-down (the rate command drops to 0) and hold that shape.
    #[default]
    Hold,
    /// Keep following the rate commands the caller sets (a policy).
    Follow,
}

/// The landing simulation's settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LandingConfig {
    /// How long to simulate after touch-down, s.
    pub duration_s: f64,
    /// rapier steps per 1/60 s frame: 16 (1.04 ms). A leg's 15 mm radius and a
    /// 6.3 m/s impact need steps of about 1 ms to catch the contact within a
    /// few mm; `docs/landing.md` has the outcomes against substeps.
    pub substeps: u32,
    /// rapier solver iterations per step.
    pub solver_iterations: usize,
    /// Mass of each yoke, kg: the paper's 52 g servo (the model's are massless).
    pub yoke_mass_kg: f64,
    /// Servo stall torque at the servo shaft, N m (a 52 g standard servo:
    /// about 1 N m). The leg joints get it times the gear ratio.
    pub stall_torque_nm: f64,
    /// Servo position gain, joint side, N m/rad.
    pub stiffness_nm_per_rad: f64,
    /// Servo rate gain, joint side, N m s/rad.
    pub damping_nms_per_rad: f64,
    /// A flexible waist: the bend servo 7's position gain, N m/rad, in
    /// place of `stiffness_nm_per_rad` (None: the waist is as stiff as the
    /// other servos).
    pub waist_stiffness_nm_per_rad: Option<f64>,
    pub friction: f64,
    pub restitution: f64,
    /// Natural frequency of rapier's contact regularisation, Hz: rapier
    /// makes each contact a spring of this frequency on the mass it stops
    /// (30 Hz, rapier's default), so a light body sinks further into it:
    /// `docs/landing.md` has the outcomes against it.
    pub contact_hz: f64,
    pub servos: LandingServos,
    /// Both halves within this tilt at the end count as upright, degrees.
    pub rest_tilt_deg: f64,
    /// Every massive body slower than this at the end (its centre of mass, and
    /// its spin times 10 cm) counts as at rest, m/s.
    pub rest_speed_m_s: f64,
    /// The peak ground force is the largest average over this window, s (a
    /// force plate's bandwidth): rigid contact stops an impact within a step,
    /// so its instantaneous force grows as 1/step and means nothing alone.
    pub force_window_s: f64,
    /// Record a [`LandingSample`] every rapier step (for plots).
    pub record_trace: bool,
}

impl Default for LandingConfig {
    fn default() -> Self {
        LandingConfig {
            duration_s: 0.5,
            substeps: 16,
            solver_iterations: 4,
            yoke_mass_kg: 0.052,
            stall_torque_nm: 1.0,
            stiffness_nm_per_rad: 20.0,
            damping_nms_per_rad: 0.3,
            waist_stiffness_nm_per_rad: None,
            friction: 0.8,
            restitution: 0.0,
            contact_hz: 30.0,
            servos: LandingServos::Hold,
            rest_tilt_deg: 30.0,
            rest_speed_m_s: 0.05,
            force_window_s: 0.005,
            record_trace: false,
        }
    }
}

impl LandingConfig {
    pub fn validate(&self) -> Result<(), LandingError> {
        let bad = |field: &str, value: f64, bound: &str| {
            Err(LandingError::Config(format!(
                "{field} = {} must be {bound}",
                crate::model::readable(value)
            )))
        };
        let within = |v: f64, lo: f64, hi: f64| (lo..=hi).contains(&v);
        let checks: [(&str, f64, bool, &str); 13] = [
            (
                "contact_hz",
                self.contact_hz,
                within(self.contact_hz, 1.0, 1e5),
                "in [1, 1e5] Hz",
            ),
            (
                "duration_s",
                self.duration_s,
                within(self.duration_s, 0.0, 60.0),
                "in [0, 60] s",
            ),
            (
                "substeps",
                self.substeps as f64,
                (1..=1024).contains(&self.substeps),
                "in [1, 1024]",
            ),
            (
                "solver_iterations",
                self.solver_iterations as f64,
                (1..=64).contains(&self.solver_iterations),
                "in [1, 64]",
            ),
            (
                "yoke_mass_kg",
                self.yoke_mass_kg,
                within(self.yoke_mass_kg, 1e-9, 10.0),
                "in [1e-9, 10] kg",
            ),
            (
                "stall_torque_nm",
                self.stall_torque_nm,
                self.stall_torque_nm > 0.0 && self.stall_torque_nm <= 1e3,
                "in (0, 1000] N m",
            ),
            (
                "stiffness_nm_per_rad",
                self.stiffness_nm_per_rad,
                within(self.stiffness_nm_per_rad, 0.0, 1e6),
                "in [0, 1e6] N m/rad",
            ),
            (
                "waist_stiffness_nm_per_rad",
                self.waist_stiffness_nm_per_rad.unwrap_or(0.0),
                within(self.waist_stiffness_nm_per_rad.unwrap_or(0.0), 0.0, 1e6),
                "in [0, 1e6] N m/rad",
            ),
            (
                "damping_nms_per_rad",
                self.damping_nms_per_rad,
                within(self.damping_nms_per_rad, 0.0, 1e4),
                "in [0, 1e4] N m s/rad",
            ),
            (
                "friction",
                self.friction,
                within(self.friction, 0.0, 10.0),
                "in [0, 10]",
            ),
            (
                "restitution",
                self.restitution,
                within(self.restitution, 0.0, 1.0),
                "in [0, 1]",
            ),
            (
                "rest_tilt_deg",
                self.rest_tilt_deg,
                within(self.rest_tilt_deg, 0.0, 180.0),
                "in [0, 180] degrees",
            ),
            (
                "force_window_s",
                self.force_window_s,
                within(self.force_window_s, 0.0, 1.0),
                "in [0, 1] s",
            ),
        ];
        for (field, value, ok, bound) in checks {
            if !ok {
                return bad(field, value, bound);
            }
        }
        if !within(self.rest_speed_m_s, 0.0, 100.0) {
            return bad("rest_speed_m_s", self.rest_speed_m_s, "in [0, 100] m/s");
        }
        Ok(())
    }

    fn robot_config(&self) -> RapierRobotConfig {
        RapierRobotConfig {
            yoke_mass_kg: self.yoke_mass_kg,
            dt_s: RAPIER_FRAME_S / self.substeps as f64,
            solver_iterations: self.solver_iterations,
            ground: true,
            friction: self.friction,
            restitution: self.restitution,
            contact_hz: self.contact_hz,
        }
    }
}

/// The outcome of a landing.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LandingReport {
    /// The body that touched first (the exact flight's touch-down).
    pub first_contact: &'static str,
    /// Largest total ground force during the landing, averaged over
    /// [`LandingConfig::force_window_s`], N.
    pub peak_force_n: f64,
    /// Resting on its feet: at rest, both halves within `rest_tilt_deg`, and only
    /// legs on the ground.
    pub on_feet: bool,
    /// Every body slower than `rest_speed_m_s` at the end.
    pub at_rest: bool,
    pub rest_tilt_front_deg: f64,
    pub rest_tilt_back_deg: f64,
    /// Largest |q − q_ref| per servo during the landing (order of
    /// [`crate::flight::JOINT_NAMES`]), rad: how far the impact forced each joint back.
    pub joint_slip_rad: [f64; 5],
    /// Servo work after touch-down, Σ ∫|τ q̇| dt, J.
    pub energy_after_touchdown_j: f64,
    /// Kinetic energy at the end, J.
    pub kinetic_energy_end_j: f64,
    /// Simulated time after touch-down, s.
    pub duration_s: f64,
    /// rapier step, s.
    pub step_s: f64,
    /// Bodies on the ground at the end, as [`BODY_NAMES`] (a foot counts as its leg).
    pub resting_on: [bool; 4],
    /// Largest foot compression, m (0 without a gear).
    pub peak_stroke_m: f64,
    /// Whether the whole robot left the ground again after its first contact.
    pub bounced: bool,
    /// When rapier blew up (its mechanical energy ten times the hand-over's),
    /// s after touch-down: the landing stopped there, and is not on its feet.
    /// More substeps or a softer contact avoid it.
    pub diverged_at_s: Option<f64>,
}

/// The landing at one rapier step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LandingSample {
    /// Time since touch-down, s.
    pub t_s: f64,
    pub tilt_front_deg: f64,
    pub tilt_back_deg: f64,
    /// q − q_ref per servo (order of [`crate::flight::JOINT_NAMES`]), rad.
    pub slip_rad: [f64; 5],
    /// Total ground force, N (this step's).
    pub ground_force_n: f64,
    /// Kinetic energy, J.
    pub kinetic_energy_j: f64,
    /// How far each foot is pushed in along its strut, m (fore left, fore
    /// right, hind left, hind right; zeros without a landing gear).
    pub foot_compression_m: [f64; 4],
    /// Every body's pose, for pictures.
    #[serde(skip)]
    pub poses: crate::render::BodyPoses,
}

/// A landing in progress: rapier from the touch-down on, with the servos.
#[derive(Debug, Clone)]
pub struct Landing {
    robot: RapierRobot,
    cfg: LandingConfig,
    first_contact: &'static str,
    servo_ref: [JointState; 5],
    command: [f64; 5],
    ranges: [[f64; 2]; 5],
    rate_limits: [f64; 5],
    gears: [f64; 5],
    torque_limits: [f64; 5],
    accel_limits: [f64; 5],
    peak_force: f64,
    /// Ground impulses of the last steps (a ring over the force window), N s.
    impulses: std::collections::VecDeque<Vector3<f64>>,
    slip: [f64; 5],
    work: f64,
    signed_work: f64,
    /// Simulated time asked for so far, s.
    requested: f64,
    /// Mechanical energy above which the run has blown up, J.
    ke_guard: f64,
    trace: Vec<LandingSample>,
    touching: [bool; 4],
    /// Largest foot compression so far, m.
    peak_stroke: f64,
    /// Whether the robot has touched the ground in rapier yet, and left it since.
    touched: bool,
    bounced: bool,
    /// When rapier blew up, s after touch-down (the landing ends there).
    diverged_at_s: Option<f64>,
}

impl Landing {
    /// Hand the flight's touch-down state over to rapier.
    pub fn start(flight: &Flight, cfg: LandingConfig) -> Result<Self, LandingError> {
        let td = flight.touchdown().ok_or(LandingError::NotTouchedDown)?;
        let mut landing = Landing::start_in_air(flight, cfg)?;
        landing.first_contact = BODY_NAMES[td.body];
        Ok(landing)
    }

    /// Hand the flight's state over to rapier wherever it is (with the ground at
    /// z = 0 only if the flight has one): for checks in free fall.
    pub fn start_in_air(flight: &Flight, cfg: LandingConfig) -> Result<Self, LandingError> {
        cfg.validate()?;
        let mut robot_cfg = cfg.robot_config();
        robot_cfg.ground = flight.has_ground();
        let robot = RapierRobot::from_flight(flight, robot_cfg)?;
        let robot_ke = robot.mechanical_energy();
        let model = flight.model();
        let gears = model.gear_ratios();
        let q = flight.joint_angles();
        let qd = flight.joint_rates();
        let command = match cfg.servos {
            LandingServos::Hold => [0.0; 5],
            LandingServos::Follow => flight.joint_commands(),
        };
        Ok(Landing {
            robot,
            cfg,
            first_contact: "none",
            servo_ref: std::array::from_fn(|j| JointState {
                angle: q[j],
                rate: qd[j],
            }),
            command,
            ranges: model.joint_ranges(),
            rate_limits: model.joint_rate_limits(),
            gears,
            torque_limits: gears.map(|g| cfg.stall_torque_nm * g),
            accel_limits: model.servos.accel_limit_rad_s2,
            peak_force: 0.0,
            impulses: std::collections::VecDeque::new(),
            slip: [0.0; 5],
            work: 0.0,
            signed_work: 0.0,
            requested: 0.0,
            ke_guard: 10.0 * robot_ke + 10.0,
            trace: Vec::new(),
            touching: [false; 4],
            peak_stroke: 0.0,
            touched: false,
            bounced: false,
            diverged_at_s: None,
        })
    }

    /// New servo rate commands (servo side, rad/s; clipped to the rate limits).
    /// Ignored when the servos hold.
    pub fn set_servo_rates(&mut self, servo_rates: &[f64; 5]) {
        if self.cfg.servos == LandingServos::Hold {
            return;
        }
        self.command = std::array::from_fn(|j| {
            let joint = servo_rates[j] / self.gears[j];
            let lim = self.rate_limits[j];
            if joint.is_finite() {
                joint.clamp(-lim, lim)
            } else {
                0.0
            }
        });
    }

    /// Simulate `duration` more seconds (whole rapier steps). Returns whether
    /// the landing is over: its duration run out, or rapier blown up
    /// ([`LandingReport::diverged_at_s`]).
    pub fn advance(&mut self, duration: f64) -> Result<bool, LandingError> {
        let dt = self.robot.step_s();
        // Against a clock of requested time, so that rounding to whole steps
        // does not add up over many calls.
        self.requested = (self.requested + duration).min(self.cfg.duration_s);
        while self.diverged_at_s.is_none() && self.robot.time_s() + 0.5 * dt < self.requested {
            self.substep()?;
        }
        Ok(self.is_over())
    }

    /// Run to the end of the landing with the current commands.
    pub fn finish(&mut self) -> Result<LandingReport, LandingError> {
        self.advance(f64::INFINITY)?;
        Ok(self.report())
    }

    /// Whether the landing is over: its duration run out, or rapier blown up.
    pub fn is_over(&self) -> bool {
        self.diverged_at_s.is_some()
            || self.robot.time_s() + 0.5 * self.robot.step_s() >= self.cfg.duration_s
    }

    fn substep(&mut self) -> Result<(), LandingError> {
        let dt = self.robot.step_s();
        let (k, c) = (self.cfg.stiffness_nm_per_rad, self.cfg.damping_nms_per_rad);
        let q = self.robot.joint_angles();
        let qd = self.robot.joint_rates();
        // Stable PD: the springs and dampers act on the end-of-step state,
        // predicted with the joints' inverse inertia, so that stiff servos on
        // light links (the yokes: at a straight waist the twist servos 5 and 9
        // can turn them alone) cannot ring up.
        // The gear's feet likewise: F = −(P + k u) − c u̇ on each foot's
        // coordinate u (positive pushes it in), on the end-of-step state
        // predicted with the feet on the ground held there.
        let u = self.robot.foot_compression_m();
        let ud = self.robot.foot_rates_m_s();
        let nf = u.len();
        let mut explicit = DVector::zeros(5 + nf);
        let mut gain = DVector::zeros(5 + nf);
        for j in 0..5 {
            let r = &self.servo_ref[j];
            // Servo 7 bends the waist (joint order q2, q3, q5, q7, q9).
            let k = match (j, self.cfg.waist_stiffness_nm_per_rad) {
                (3, Some(kw)) => kw,
                _ => k,
            };
            explicit[j] = k * (r.angle - q[j] - dt * qd[j]) + c * (r.rate - qd[j]);
            gain[j] = k * dt * dt + c * dt;
        }
        if let Some(g) = self.robot.gear() {
            let (kf, cf) = (g.spring_n_per_m, g.damping_ns_per_m);
            for f in 0..nf {
                explicit[5 + f] = -g.preload_n - kf * (u[f] + dt * ud[f]) - cf * ud[f];
                gain[5 + f] = kf * dt * dt + cf * dt;
            }
        }
        let pinned = self.robot.feet_on_ground();
        let implicit = self
            .robot
            .internal_inverse_inertia(&pinned)
            .and_then(|b| {
                (DMatrix::identity(5 + nf, 5 + nf) + DMatrix::from_diagonal(&gain) * b)
                    .lu()
                    .solve(&explicit)
            })
            .unwrap_or(explicit);
        let tau: [f64; 5] = std::array::from_fn(|j| {
            implicit[j].clamp(-self.torque_limits[j], self.torque_limits[j])
        });
        let foot_force: Vec<f64> = (0..nf).map(|f| implicit[5 + f]).collect();
        self.robot.set_joint_torques(&tau);
        if nf > 0 {
            self.robot.set_foot_forces(&foot_force);
        }
        self.robot.step();
        let u = self.robot.foot_compression_m();
        for &uf in &u {
            self.peak_stroke = self.peak_stroke.max(uf);
        }
        let qd_before = qd;
        let qd = self.robot.joint_rates();
        let q = self.robot.joint_angles();
        for j in 0..5 {
            // The impulse τ dt changes the kinetic energy by τ dt times the mean
            // of the rates before and after: the exact work of the step.
            let power = tau[j] * 0.5 * (qd_before[j] + qd[j]);
            self.work += power.abs() * dt;
            self.signed_work += power * dt;
            self.servo_ref[j] =
                self.servo_ref[j].run(self.command[j], self.ranges[j], self.accel_limits[j], dt);
            self.slip[j] = self.slip[j].max((q[j] - self.servo_ref[j].angle).abs());
        }
        let (force, touching) = self.robot.ground_contact();
        let window = ((self.cfg.force_window_s / dt).round() as usize).max(1);
        self.impulses.push_back(force * dt);
        if self.impulses.len() > window {
            self.impulses.pop_front();
        }
        let mean = self.impulses.iter().sum::<Vector3<f64>>() / (window as f64 * dt);
        self.peak_force = self.peak_force.max(mean.norm());
        if self.cfg.record_trace {
            let [tf, tb] = self.robot.tilts_deg();
            self.trace.push(LandingSample {
                t_s: self.robot.time_s(),
                tilt_front_deg: tf,
                tilt_back_deg: tb,
                slip_rad: std::array::from_fn(|j| q[j] - self.servo_ref[j].angle),
                ground_force_n: force.norm(),
                kinetic_energy_j: self.robot.kinetic_energy(),
                foot_compression_m: std::array::from_fn(|f| u.get(f).copied().unwrap_or(0.0)),
                poses: self.robot.body_poses(),
            });
        }
        let any = touching.iter().any(|&t| t);
        if any {
            self.touched = true;
        } else if self.touched {
            // In the air again after the first contact.
            self.bounced = true;
        }
        self.touching = touching;
        // Nothing but the servos adds mechanical energy after touch-down, and
        // they cannot add more than a few joules: ten times the hand-over's
        // is a blow-up.
        let ke = self.robot.mechanical_energy();
        if !ke.is_finite() || ke > self.ke_guard {
            self.diverged_at_s = Some(self.robot.time_s());
        }
        Ok(())
    }

    /// The true state that observations are made of, now (the sensors set
    /// the estimates: [`crate::sensors::Sensors::measure`]); `touchdown_s`
    /// is the flight's time of touch-down (the clock goes on from it).
    pub fn observed_state(&self, touchdown_s: f64) -> ObservedState {
        let r = &self.robot;
        let down = Vector3::new(0.0, 0.0, -1.0);
        let front = r.body_rotation(FRONT);
        let m = r.total_mass_kg();
        ObservedState {
            joint_angles: r.joint_angles(),
            joint_rates: r.joint_rates(),
            front_gyro: front.transpose() * r.body_velocity(FRONT).1,
            front_gravity: front.transpose() * down,
            back_gravity: r.body_rotation(BACK).transpose() * down,
            time_s: touchdown_s + r.time_s(),
            com_height_m: r.com().z,
            com_vertical_velocity_m_s: r.linear_momentum().z / m,
            front_angular_momentum: front.transpose() * r.angular_momentum(),
            front_rotation: front,
            estimated_height_m: 0.0,
            estimated_front_momentum: Vector3::zeros(),
            release_side: 0.0,
        }
    }

    /// The samples recorded so far (with [`LandingConfig::record_trace`]).
    pub fn trace(&self) -> &[LandingSample] {
        &self.trace
    }

    /// The robot underneath.
    pub fn robot(&self) -> &RapierRobot {
        &self.robot
    }

    /// Servo work since touch-down, Σ ∫|τ q̇| dt, J.
    pub fn work_j(&self) -> f64 {
        self.work
    }

    /// Signed servo work since touch-down, Σ ∫τ q̇ dt, J (the work-energy check).
    pub fn signed_work_j(&self) -> f64 {
        self.signed_work
    }

    /// The outcome so far.
    pub fn report(&self) -> LandingReport {
        let [tf, tb] = self.robot.tilts_deg();
        // The four bodies with mass (a 10 cm lever for their spin); the yokes
        // are inside the waist.
        let at_rest = (0..4).all(|i| {
            let (v, w) = self.robot.body_velocity(i);
            v.norm() < self.cfg.rest_speed_m_s && w.norm() * 0.1 < self.cfg.rest_speed_m_s
        });
        let t = &self.touching;
        let a_leg_touches = t[FORE_LEGS] || t[HIND_LEGS];
        let at_rest = at_rest && self.diverged_at_s.is_none();
        let on_feet = at_rest
            && tf <= self.cfg.rest_tilt_deg
            && tb <= self.cfg.rest_tilt_deg
            && a_leg_touches
            && !t[FRONT]
            && !t[BACK];
        LandingReport {
            first_contact: self.first_contact,
            peak_force_n: self.peak_force,
            on_feet,
            at_rest,
            rest_tilt_front_deg: tf,
            rest_tilt_back_deg: tb,
            joint_slip_rad: self.slip,
            energy_after_touchdown_j: self.work,
            kinetic_energy_end_j: self.robot.kinetic_energy(),
            duration_s: self.robot.time_s(),
            step_s: self.robot.step_s(),
            resting_on: self.touching,
            peak_stroke_m: self.peak_stroke,
            bounced: self.bounced,
            diverged_at_s: self.diverged_at_s,
        }
    }
}

//! # sensors: what the robot's own sensors get wrong
//!
//! The `[sensor]` observations of [`crate::spaces::OBS_NAMES`] as the robot
//! measures them, and the `[estimate]`s its firmware computes from them:
//! * the height above the ground: the release height, as a downward
//!   rangefinder measures it while the robot is held, less g t²/2;
//! * the angular momentum about the centre of mass: at release the joints
//!   are still, so it is the locked inertia of the release shape (the nominal
//!   robot's, [`release_inertia`]) times the gyro; in flight it is conserved
//!   in the world, and the firmware turns it into the front half's axes with
//!   the same attitude estimate that gives it the gravity direction. Its
//!   errors: the gyro's at release, the masses' spread (the nominal inertia),
//!   and the attitude's. After touch-down it is no longer conserved, and the
//!   estimate goes on as if it were;
//! * the release side: the sign of the measured gravity direction's y (front
//!   half's axes) at release, held for the flight. The mirror image of a
//!   release is a release of the other side, so a policy may fly every
//!   release as one of side +1 and mirror its commands on the others.
//!
//! [`ObservedState`] is what an observation is made of: the truth a simulator
//! reads off its state, and what [`Sensors::measure`] makes of it.
//! [`SensorErrors`] holds the size of each error with its reason;
//! [`SensorErrors::ROBUST`] is the `robust` preset's, [`SensorErrors::NONE`]
//! the `paper` preset's (every observation exact). Per release,
//! [`SensorErrors::draw`] fixes the errors that stay put for a flight (gyro
//! bias, attitude error, control latency, release range error); [`Sensors`]
//! then measures each control step, drawing the gyro's white noise from its
//! own seeded stream.
//!
//! Frames as in [`crate::spaces`]: the gyro and gravity direction in the
//! front half's axes; rates rad/s, angles rad.
//!
//! The servos' own spread (rate and acceleration limits per servo) is drawn
//! with the robot, in [`crate::release::Randomization::sample`].

use crate::draw::{random_axis, uniform_within};
use crate::dynamics::{MassProperties, ShapeFrame, ShapeMotion, FRONT};
use crate::model::RobotModel;
use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

/// What an observation is made of, whichever simulator holds the state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObservedState {
    /// q2, q3, q5, q7, q9, rad.
    pub joint_angles: [f64; 5],
    /// Their rates, rad/s.
    pub joint_rates: [f64; 5],
    /// The front half's angular velocity in its own axes, rad/s.
    pub front_gyro: Vector3<f64>,
    /// Unit gravity direction in the front half's axes.
    pub front_gravity: Vector3<f64>,
    /// Unit gravity direction in the back half's axes.
    pub back_gravity: Vector3<f64>,
    /// Time since release, s.
    pub time_s: f64,
    pub com_height_m: f64,
    pub com_vertical_velocity_m_s: f64,
    /// Angular momentum about the centre of mass in the front half's axes, kg m²/s.
    pub front_angular_momentum: Vector3<f64>,
    /// Rotation taking the front half's axes into world axes (for the
    /// sensors' estimates; not observed).
    pub front_rotation: Matrix3<f64>,
    /// The firmware's height estimate, m ([`Sensors::measure`] sets it).
    pub estimated_height_m: f64,
    /// The firmware's angular momentum estimate, front half's axes, kg m²/s
    /// ([`Sensors::measure`] sets it).
    pub estimated_front_momentum: Vector3<f64>,
    /// The firmware's release side, +1 or −1: the sign of the front
    /// gravity direction's y as it measured it at release
    /// ([`Sensors::measure`] sets it). Its mirror image is
    /// the other side, so a policy can fly every release as one of side +1.
    pub release_side: f64,
}

/// The sensor errors of a preset. Every field zero: exact observations.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorErrors {
    /// Gyro white noise, σ of each sample on each axis, rad/s.
    pub gyro_noise_rad_s: f64,
    /// Gyro bias on each axis, uniform within ± this, drawn per release, rad/s.
    pub gyro_bias_rad_s: f64,
    /// Error of the attitude estimate at release: the estimated gravity
    /// direction is rotated by an angle uniform in [0, this] about a uniform
    /// random axis, rad. In flight the accelerometer reads zero, so the
    /// firmware integrates the gyro from there: its bias turns the estimate
    /// further, by the bias times the time since release (to first order).
    pub attitude_error_rad: f64,
    /// Encoder resolution, rad: every joint angle is rounded to a multiple
    /// of it, and the joint rates are the rounded angles' difference over the
    /// last control period, as the firmware computes them. 0: exact angles
    /// and instantaneous rates.
    pub encoder_quantum_rad: f64,
    /// Control latency, uniform in [0, this] control periods, drawn per
    /// release: each command takes effect that late (in flight; the landing
    /// applies commands at once).
    pub latency_periods: f64,
    /// Error of the release height, as a downward rangefinder measures it
    /// while the robot is held: uniform within ± this, m. The firmware's
    /// height estimate is that range minus g t²/2.
    pub range_error_m: f64,
}

impl SensorErrors {
    /// Exact observations (the `paper` preset).
    pub const NONE: SensorErrors = SensorErrors {
        gyro_noise_rad_s: 0.0,
        gyro_bias_rad_s: 0.0,
        attitude_error_rad: 0.0,
        encoder_quantum_rad: 0.0,
        latency_periods: 0.0,
        range_error_m: 0.0,
    };

    /// The `robust` preset's errors, each a datasheet class with margin:
    /// * gyro noise 0.1 °/s per sample: a consumer MEMS IMU's 0.003 to 0.004
    ///   °/s/√Hz (TDK ICM-426xx class) over a 1 kHz output bandwidth;
    /// * gyro bias ±1 °/s: that class's ±0.5 °/s zero-rate offset, doubled for
    ///   temperature and mounting;
    /// * attitude error 2°: levelling by the accelerometer while a hand holds
    ///   the robot (the hand's motion, not the sensor, dominates);
    /// * encoder 2π/4096 rad (0.088°): a 12-bit magnetic encoder or a servo
    ///   potentiometer read by a 12-bit ADC;
    /// * latency up to one control period (20 ms at 50 Hz): a command sent
    ///   just after the servo's PWM frame waits for the next;
    /// * range error ±3 cm: a time-of-flight rangefinder's ±2 cm (ST VL53L1X
    ///   class) plus the centre of mass's offset from the sensor.
    pub const ROBUST: SensorErrors = SensorErrors {
        gyro_noise_rad_s: 0.1 * std::f64::consts::PI / 180.0,
        gyro_bias_rad_s: 1.0 * std::f64::consts::PI / 180.0,
        attitude_error_rad: 2.0 * std::f64::consts::PI / 180.0,
        encoder_quantum_rad: 2.0 * std::f64::consts::PI / 4096.0,
        latency_periods: 1.0,
        range_error_m: 0.03,
    };

    /// Whether every observation is exact.
    pub fn is_exact(&self) -> bool {
        *self == Self::NONE
    }

    /// Each error a fraction `s` of the way from `self` to `other`.
    pub fn lerp(&self, other: &SensorErrors, s: f64) -> SensorErrors {
        let l = |a: f64, b: f64| a + s * (b - a);
        SensorErrors {
            gyro_noise_rad_s: l(self.gyro_noise_rad_s, other.gyro_noise_rad_s),
            gyro_bias_rad_s: l(self.gyro_bias_rad_s, other.gyro_bias_rad_s),
            attitude_error_rad: l(self.attitude_error_rad, other.attitude_error_rad),
            encoder_quantum_rad: l(self.encoder_quantum_rad, other.encoder_quantum_rad),
            latency_periods: l(self.latency_periods, other.latency_periods),
            range_error_m: l(self.range_error_m, other.range_error_m),
        }
    }

    /// The fields by name, for checks and docs.
    pub fn fields(&self) -> [(&'static str, f64, f64); 6] {
        [
            ("sensors.gyro_noise_rad_s", self.gyro_noise_rad_s, 1.0),
            ("sensors.gyro_bias_rad_s", self.gyro_bias_rad_s, 1.0),
            ("sensors.attitude_error_rad", self.attitude_error_rad, 0.5),
            ("sensors.encoder_quantum_rad", self.encoder_quantum_rad, 0.1),
            ("sensors.latency_periods", self.latency_periods, 1.0),
            ("sensors.range_error_m", self.range_error_m, 0.5),
        ]
    }

    /// Draw one release's errors. With [`SensorErrors::NONE`] nothing is
    /// drawn and `rng` is left as it was.
    pub fn draw(&self, rng: &mut ChaCha8Rng) -> SensorDraw {
        if self.is_exact() {
            return SensorDraw::EXACT;
        }
        let gyro_bias_rad_s = Vector3::from_fn(|_, _| uniform_within(self.gyro_bias_rad_s, rng));
        let attitude_error = random_axis(rng) * rng.random_range(0.0..=self.attitude_error_rad);
        SensorDraw {
            gyro_bias_rad_s,
            attitude_error,
            latency_periods: rng.random_range(0.0..=self.latency_periods),
            range_error_m: uniform_within(self.range_error_m, rng),
            noise_seed: rng.random(),
            gyro_noise_rad_s: self.gyro_noise_rad_s,
            encoder_quantum_rad: self.encoder_quantum_rad,
        }
    }
}

/// One release's sensor errors (see [`SensorErrors`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorDraw {
    /// The gyro's bias, front half axes, rad/s.
    pub gyro_bias_rad_s: Vector3<f64>,
    /// The attitude estimate's error at release, as a rotation vector in the
    /// front half's axes, rad.
    pub attitude_error: Vector3<f64>,
    /// How late each command takes effect, in control periods.
    pub latency_periods: f64,
    /// The measured release height minus the true one, m.
    pub range_error_m: f64,
    /// Seed of the gyro's white-noise stream.
    pub noise_seed: u64,
    pub gyro_noise_rad_s: f64,
    pub encoder_quantum_rad: f64,
}

impl SensorDraw {
    /// No error at all.
    pub const EXACT: SensorDraw = SensorDraw {
        gyro_bias_rad_s: Vector3::new(0.0, 0.0, 0.0),
        attitude_error: Vector3::new(0.0, 0.0, 0.0),
        latency_periods: 0.0,
        range_error_m: 0.0,
        noise_seed: 0,
        gyro_noise_rad_s: 0.0,
        encoder_quantum_rad: 0.0,
    };
}

/// The robot's sensors through one flight: they turn the true state into
/// what the firmware sees.
#[derive(Debug, Clone)]
pub struct Sensors {
    draw: SensorDraw,
    noise: ChaCha8Rng,
    /// The release's centre-of-mass height as the rangefinder gave it, m.
    release_range_m: f64,
    /// The rounded joint angles of the last measurement (for the rates).
    last_angles: Option<[f64; 5]>,
    /// The control period, s (the rates' difference quotient).
    period_s: f64,
    /// The nominal locked inertia of the release shape, front half's axes, kg m².
    release_inertia: Matrix3<f64>,
    /// The angular momentum the firmware took at release, in the world as it
    /// believes it to be, kg m²/s.
    world_momentum: Option<Vector3<f64>>,
    /// The release side the firmware took at release, +1 or −1.
    release_side: Option<f64>,
}

/// The locked inertia about the centre of mass of `model` held rigid in
/// `shape_rad` (q2, q3, q5, q7, q9), in the front half's axes, kg m²: what
/// turns the front half's gyro into the angular momentum while the joints
/// are still.
pub fn release_inertia(model: &RobotModel, shape_rad: &[f64; 5]) -> Matrix3<f64> {
    let mp = MassProperties::new(model);
    let frame = ShapeFrame::new(
        &mp,
        &ShapeMotion {
            q: *shape_rad,
            ..ShapeMotion::default()
        },
    );
    let rot = frame.bodies[FRONT].rot;
    rot.transpose() * frame.inertia_locked * rot
}

/// Gravity, m/s², as the firmware's height estimate takes it.
const G: f64 = crate::flight::GRAVITY;

impl Sensors {
    /// The sensors of a flight released at `release_height_m` (true centre of
    /// mass height), read every `period_s`, whose firmware takes
    /// `release_inertia` (front half's axes, kg m²) as the release shape's.
    pub fn new(
        draw: SensorDraw,
        release_height_m: f64,
        period_s: f64,
        release_inertia: Matrix3<f64>,
    ) -> Self {
        Sensors {
            noise: ChaCha8Rng::seed_from_u64(draw.noise_seed),
            release_range_m: release_height_m + draw.range_error_m,
            last_angles: None,
            period_s,
            release_inertia,
            world_momentum: None,
            release_side: None,
            draw,
        }
    }

    /// This release's errors.
    pub fn draw(&self) -> &SensorDraw {
        &self.draw
    }

    /// The firmware's height estimate at `time_s` since release: the
    /// release range minus the free fall, never below 0, m.
    pub fn estimated_height_m(&self, time_s: f64) -> f64 {
        (self.release_range_m - 0.5 * G * time_s * time_s).max(0.0)
    }

    /// What the robot measures of `truth` (one control step's reading; the
    /// first is the release's): its `[sensor]` fields with their errors and
    /// the `[estimate]`s from them; the privileged fields stay exact.
    pub fn measure(&mut self, truth: &ObservedState) -> ObservedState {
        let mut m = *truth;
        m.estimated_height_m = self.estimated_height_m(truth.time_s);
        let d = self.draw;
        // The attitude estimate's error: F's estimated axes are its true ones
        // turned by `err`.
        let err =
            UnitQuaternion::from_scaled_axis(d.attitude_error + d.gyro_bias_rad_s * truth.time_s);
        if d != SensorDraw::EXACT {
            self.corrupt(truth, &err, &mut m);
        }
        let inertia = self.release_inertia;
        let believed = truth.front_rotation * err.inverse().to_rotation_matrix().into_inner();
        let world = *self
            .world_momentum
            .get_or_insert_with(|| believed * (inertia * m.front_gyro));
        m.estimated_front_momentum = believed.transpose() * world;
        let y = m.front_gravity.y;
        m.release_side = *self
            .release_side
            .get_or_insert_with(|| if y >= 0.0 { 1.0 } else { -1.0 });
        m
    }

    /// The errors of the encoders, the gyro and the attitude estimate.
    fn corrupt(&mut self, truth: &ObservedState, err: &UnitQuaternion<f64>, m: &mut ObservedState) {
        let d = self.draw;
        if d.encoder_quantum_rad > 0.0 {
            let q = d.encoder_quantum_rad;
            let angles = truth.joint_angles.map(|a| (a / q).round() * q);
            let last = self.last_angles.unwrap_or(angles);
            m.joint_angles = angles;
            m.joint_rates = std::array::from_fn(|j| (angles[j] - last[j]) / self.period_s);
            self.last_angles = Some(angles);
        }
        let noise = Vector3::from_fn(|_, _| {
            let z: f64 = StandardNormal.sample(&mut self.noise);
            d.gyro_noise_rad_s * z
        });
        m.front_gyro = truth.front_gyro + d.gyro_bias_rad_s + noise;
        m.front_gravity = err * truth.front_gravity;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn truth(t: f64) -> ObservedState {
        ObservedState {
            joint_angles: [0.1, 0.2, 0.3, 0.4, 0.5],
            joint_rates: [1.0; 5],
            front_gyro: Vector3::new(0.5, -0.2, 0.1),
            front_gravity: Vector3::new(0.0, 0.0, 1.0),
            back_gravity: Vector3::new(0.0, 0.0, 1.0),
            time_s: t,
            com_height_m: 2.0,
            com_vertical_velocity_m_s: 0.0,
            front_angular_momentum: Vector3::zeros(),
            front_rotation: Matrix3::identity(),
            estimated_height_m: 0.0,
            estimated_front_momentum: Vector3::zeros(),
            release_side: 0.0,
        }
    }

    fn draws(n: usize, seed: u64) -> Vec<SensorDraw> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..n)
            .map(|_| SensorErrors::ROBUST.draw(&mut rng))
            .collect()
    }

    fn mean_sd(x: &[f64]) -> (f64, f64) {
        let n = x.len() as f64;
        let m = x.iter().sum::<f64>() / n;
        (
            m,
            (x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / n).sqrt(),
        )
    }

    /// A uniform draw on [-a, a] has mean 0 and sd a/√3; on [0, a], a/2 and a/√12.
    #[test]
    fn each_per_release_error_has_its_stated_distribution() {
        let e = SensorErrors::ROBUST;
        let d = draws(20_000, 3);
        let tol = |a: f64| 0.03 * a;
        let bias: Vec<f64> = d
            .iter()
            .flat_map(|d| d.gyro_bias_rad_s.iter().copied())
            .collect();
        let (m, s) = mean_sd(&bias);
        assert!(m.abs() < tol(e.gyro_bias_rad_s), "bias mean {m}");
        assert!((s - e.gyro_bias_rad_s / 3f64.sqrt()).abs() < tol(e.gyro_bias_rad_s));
        assert!(bias.iter().all(|b| b.abs() <= e.gyro_bias_rad_s));
        let lat: Vec<f64> = d.iter().map(|d| d.latency_periods).collect();
        let (m, s) = mean_sd(&lat);
        assert!(
            (m - 0.5).abs() < 0.01 && (s - 1.0 / 12f64.sqrt()).abs() < 0.01,
            "{m} {s}"
        );
        assert!(lat.iter().all(|l| (0.0..=1.0).contains(l)));
        let range: Vec<f64> = d.iter().map(|d| d.range_error_m).collect();
        let (m, s) = mean_sd(&range);
        assert!(
            m.abs() < tol(0.03) && (s - 0.03 / 3f64.sqrt()).abs() < tol(0.03),
            "{m} {s}"
        );
        let att: Vec<f64> = d.iter().map(|d| d.attitude_error.norm()).collect();
        let (m, s) = mean_sd(&att);
        let a = e.attitude_error_rad;
        assert!((m - a / 2.0).abs() < tol(a) && (s - a / 12f64.sqrt()).abs() < tol(a));
        // The axis is uniform on the sphere: each component's mean square is 1/3.
        let z2 = d
            .iter()
            .map(|d| (d.attitude_error.z / d.attitude_error.norm()).powi(2));
        let z2 = z2.sum::<f64>() / d.len() as f64;
        assert!((z2 - 1.0 / 3.0).abs() < 0.01, "{z2}");
    }

    #[test]
    fn the_gyro_noise_is_white_with_its_stated_sd_around_the_bias() {
        let e = SensorErrors::ROBUST;
        let draw = draws(1, 7)[0];
        let mut s = Sensors::new(draw, 2.0, 0.02, Matrix3::identity());
        let t = truth(0.0);
        let (mut xs, mut lag) = (Vec::new(), 0.0);
        let mut prev = 0.0;
        for k in 0..20_000 {
            let m = s.measure(&t);
            let x = m.front_gyro.x - t.front_gyro.x - draw.gyro_bias_rad_s.x;
            if k > 0 {
                lag += x * prev;
            }
            prev = x;
            xs.push(x);
        }
        let (m, sd) = mean_sd(&xs);
        let sigma = e.gyro_noise_rad_s;
        assert!(
            m.abs() < 0.03 * sigma && (sd - sigma).abs() < 0.02 * sigma,
            "{m} {sd}"
        );
        let rho = lag / (xs.len() as f64 * sd * sd);
        assert!(rho.abs() < 0.03, "lag-1 correlation {rho}");
    }

    #[test]
    fn encoders_round_angles_and_difference_them_into_rates() {
        let q = SensorErrors::ROBUST.encoder_quantum_rad;
        let mut s = Sensors::new(draws(1, 1)[0], 2.0, 0.02, Matrix3::identity());
        let first = s.measure(&truth(0.0));
        for (m, t) in first.joint_angles.iter().zip(truth(0.0).joint_angles) {
            assert!((m - t).abs() <= 0.5 * q + 1e-15);
            assert!(((m / q).round() - m / q).abs() < 1e-9);
        }
        assert_eq!(
            first.joint_rates, [0.0; 5],
            "no difference before a second reading"
        );
        let mut later = truth(0.02);
        later.joint_angles = later.joint_angles.map(|a| a + 0.01);
        let second = s.measure(&later);
        for j in 0..5 {
            let want = (second.joint_angles[j] - first.joint_angles[j]) / 0.02;
            assert!((second.joint_rates[j] - want).abs() < 1e-12);
            assert!((second.joint_rates[j] - 0.5).abs() <= q / 0.02 + 1e-12);
        }
    }

    #[test]
    fn the_attitude_error_is_the_release_error_plus_the_integrated_bias() {
        let draw = draws(1, 5)[0];
        let mut s = Sensors::new(draw, 2.0, 0.02, Matrix3::identity());
        for t in [0.0, 0.3, 0.6] {
            let m = s.measure(&truth(t));
            let angle = m.front_gravity.angle(&truth(t).front_gravity);
            let bound = draw.attitude_error.norm() + draw.gyro_bias_rad_s.norm() * t;
            assert!(angle <= bound + 1e-12 && (m.front_gravity.norm() - 1.0).abs() < 1e-12);
        }
        let m0 = s.measure(&truth(0.0));
        let want = draw.attitude_error.norm();
        let angle0 = m0.front_gravity.angle(&truth(0.0).front_gravity);
        // The angle to the truth is the rotation's, less its component along gravity.
        assert!(angle0 <= want + 1e-12 && angle0 > 0.0);
    }

    #[test]
    fn the_same_seed_gives_the_same_errors_and_none_draws_nothing() {
        assert_eq!(draws(50, 9), draws(50, 9));
        assert_ne!(draws(50, 9), draws(50, 10));
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let before = rng.clone();
        assert_eq!(SensorErrors::NONE.draw(&mut rng), SensorDraw::EXACT);
        assert_eq!(rng, before);
        let mut s = Sensors::new(SensorDraw::EXACT, 2.0, 0.02, Matrix3::identity());
        let t = truth(0.4);
        let m = s.measure(&t);
        assert_eq!(
            m,
            ObservedState {
                estimated_height_m: 2.0 - 0.5 * G * 0.16,
                // The identity inertia and rotation: the momentum is the gyro.
                estimated_front_momentum: t.front_gyro,
                // Gravity (0, 0, 1): y = 0 counts as side +1.
                release_side: 1.0,
                ..t
            }
        );
    }

    #[test]
    fn the_height_estimate_is_the_measured_range_less_the_fall() {
        let s = Sensors::new(
            SensorDraw {
                range_error_m: 0.02,
                ..SensorDraw::EXACT
            },
            1.5,
            0.02,
            Matrix3::identity(),
        );
        assert_eq!(s.estimated_height_m(0.0), 1.52);
        assert!((s.estimated_height_m(0.5) - (1.52 - 0.5 * G * 0.25)).abs() < 1e-12);
        assert_eq!(s.estimated_height_m(5.0), 0.0);
    }

    #[test]
    fn the_release_side_is_the_sign_of_the_first_gravity_y_and_is_held() {
        for (y, side) in [(0.3, 1.0), (-0.3, -1.0)] {
            let mut s = Sensors::new(SensorDraw::EXACT, 2.0, 0.02, Matrix3::identity());
            let mut t = truth(0.0);
            t.front_gravity = Vector3::new(0.0, y, (1.0f64 - y * y).sqrt());
            assert_eq!(s.measure(&t).release_side, side);
            // Later readings on the other side change nothing.
            t.time_s = 0.3;
            t.front_gravity.y = -y;
            assert_eq!(s.measure(&t).release_side, side);
        }
        // Measured with the attitude estimate's error: an error of 0.2 rad
        // about x turns gravity (0, 0.1, 0.995) to negative y.
        let draw = SensorDraw {
            attitude_error: Vector3::new(0.2, 0.0, 0.0),
            ..SensorDraw::EXACT
        };
        let mut s = Sensors::new(draw, 2.0, 0.02, Matrix3::identity());
        let mut t = truth(0.0);
        t.front_gravity = Vector3::new(0.0, 0.1, (1.0f64 - 0.01).sqrt());
        assert_eq!(s.measure(&t).release_side, -1.0);
    }
}

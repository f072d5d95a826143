//! # release: how each episode's release is drawn
//!
//! [`Randomization`] is the spread of the release (attitude, spin, drop
//! height), of the robot (masses, servo rate and acceleration limits) and of
//! its sensors ([`SensorErrors`]) around the model's exact drop (`docs/model.md`, Release). [`Randomization::PAPER`] is that
//! drop itself; [`Randomization::ROBUST`] is the `robust` preset. Angles
//! are about world axes: roll about x away from upside down, then pitch
//! about y.

use crate::draw::{random_axis, uniform_within};
use crate::flight::Release;
use crate::model::RobotModel;
use crate::sensors::SensorErrors;
use nalgebra::{UnitQuaternion, Vector3};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// A release spread that cannot be sampled: which field, and its bound.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("randomization.{field} = {value} must be {bound}")]
pub struct RandomizationError {
    pub field: &'static str,
    pub value: f64,
    pub bound: &'static str,
}

/// A named release preset: the model's exact drop, or randomised releases.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "lowercase")]
pub enum Preset {
    /// The model's exact 2 m drop ([`Randomization::PAPER`]).
    #[default]
    Paper,
    /// Randomised releases and robots ([`Randomization::ROBUST`]).
    Robust,
}

impl Preset {
    /// The preset's release spread.
    pub fn randomization(self) -> Randomization {
        match self {
            Preset::Paper => Randomization::PAPER,
            Preset::Robust => Randomization::ROBUST,
        }
    }

    /// Its name, as the command lines and checkpoints spell it.
    pub fn name(self) -> &'static str {
        match self {
            Preset::Paper => "paper",
            Preset::Robust => "robust",
        }
    }
}

impl std::fmt::Display for Preset {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Release randomisation: each spread is uniform; zero means exact.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Randomization {
    /// Roll about world x away from upside down (180°), ± degrees.
    pub roll_deg: f64,
    /// Pitch about world y, ± degrees.
    pub pitch_deg: f64,
    /// Initial spin magnitude up to this, about a uniformly random axis, rad/s.
    pub spin_rad_s: f64,
    /// Centre-of-mass drop height range, m.
    pub drop_height_m: [f64; 2],
    /// Relative spread of every mass, ± fraction.
    pub mass_spread: f64,
    /// Relative spread of every servo rate limit, ± fraction, drawn per servo.
    pub servo_limit_spread: f64,
    /// Relative spread of every joint's acceleration limit, ± fraction, drawn per servo.
    pub servo_accel_spread: f64,
    /// The errors of the robot's sensors and control loop.
    pub sensors: SensorErrors,
}

impl Randomization {
    /// The model's exact release.
    pub const PAPER: Randomization = Randomization {
        roll_deg: 0.0,
        pitch_deg: 0.0,
        spin_rad_s: 0.0,
        drop_height_m: [2.0, 2.0],
        mass_spread: 0.0,
        servo_limit_spread: 0.0,
        servo_accel_spread: 0.0,
        sensors: SensorErrors::NONE,
    };
    /// Roll 180 ± 45°, pitch ± 20°, spin up to 1 rad/s, drop 1.2 to 3 m,
    /// masses ± 10 %, each servo's rate and acceleration limits ± 15 % (the
    /// spread of one hobby-servo model across units, loads and battery
    /// charge), and [`SensorErrors::ROBUST`].
    pub const ROBUST: Randomization = Randomization {
        roll_deg: 45.0,
        pitch_deg: 20.0,
        spin_rad_s: 1.0,
        drop_height_m: [1.2, 3.0],
        mass_spread: 0.1,
        servo_limit_spread: 0.15,
        servo_accel_spread: 0.15,
        sensors: SensorErrors::ROBUST,
    };

    /// The same releases, masses and servo spread, with exact sensors and no
    /// control latency (the ablation of the sensor errors).
    pub fn without_sensor_errors(self) -> Randomization {
        Randomization {
            sensors: SensorErrors::NONE,
            ..self
        }
    }

    /// The spread a fraction `s` of the way from `self` to `other`: every
    /// spread and both drop-height bounds linearly (for curricula that widen
    /// the releases from [`Randomization::PAPER`] to a preset). `s` is clamped
    /// to [0, 1].
    pub fn lerp(&self, other: &Randomization, s: f64) -> Randomization {
        let s = s.clamp(0.0, 1.0);
        let l = |a: f64, b: f64| a + s * (b - a);
        Randomization {
            roll_deg: l(self.roll_deg, other.roll_deg),
            pitch_deg: l(self.pitch_deg, other.pitch_deg),
            spin_rad_s: l(self.spin_rad_s, other.spin_rad_s),
            drop_height_m: [
                l(self.drop_height_m[0], other.drop_height_m[0]),
                l(self.drop_height_m[1], other.drop_height_m[1]),
            ],
            mass_spread: l(self.mass_spread, other.mass_spread),
            servo_limit_spread: l(self.servo_limit_spread, other.servo_limit_spread),
            servo_accel_spread: l(self.servo_accel_spread, other.servo_accel_spread),
            sensors: self.sensors.lerp(&other.sensors, s),
        }
    }

    /// Why this spread cannot be sampled, if it cannot: the field and its bound.
    pub fn check(&self) -> Result<(), RandomizationError> {
        let bad = |field: &'static str, value: f64, bound: &'static str| {
            Err(RandomizationError {
                field,
                value,
                bound,
            })
        };
        let [h0, h1] = self.drop_height_m;
        let spreads = [
            ("roll_deg", self.roll_deg, 180.0),
            ("pitch_deg", self.pitch_deg, 90.0),
            ("spin_rad_s", self.spin_rad_s, 100.0),
        ];
        for (field, v, max) in spreads {
            if !(0.0..=max).contains(&v) {
                return bad(field, v, "in [0, its largest meaningful value]");
            }
        }
        if !(h0 > 0.0 && h0.is_finite()) {
            return bad("drop_height_m[0]", h0, "> 0");
        }
        if !(h1 >= h0 && h1.is_finite()) {
            return bad("drop_height_m[1]", h1, ">= drop_height_m[0]");
        }
        for (field, v) in [
            ("mass_spread", self.mass_spread),
            ("servo_limit_spread", self.servo_limit_spread),
            ("servo_accel_spread", self.servo_accel_spread),
        ] {
            if !(0.0..1.0).contains(&v) {
                return bad(field, v, "in [0, 1)");
            }
        }
        for (field, v, max) in self.sensors.fields() {
            if !(0.0..=max).contains(&v) {
                return bad(field, v, "in [0, its largest meaningful value]");
            }
        }
        Ok(())
    }

    /// Refuse `base` if a robot this spread can draw from it leaves the
    /// model's bounds ([`RobotModel::validate`]): every spread field at both
    /// of its extremes, the field and the extreme named.
    pub fn check_model(&self, base: &RobotModel) -> Result<(), crate::model::ModelError> {
        for sign in [-1.0, 1.0] {
            let mut m = *base;
            m.torso.mass_kg *= 1.0 + sign * self.mass_spread;
            m.legs.mass_kg *= 1.0 + sign * self.mass_spread;
            for v in m.servos.rate_limit_rad_s.iter_mut() {
                *v *= 1.0 + sign * self.servo_limit_spread;
            }
            for v in m.servos.accel_limit_rad_s2.iter_mut() {
                *v *= 1.0 + sign * self.servo_accel_spread;
            }
            m.validate().map_err(|e| crate::model::ModelError::Spread {
                extreme: if sign < 0.0 { "low" } else { "high" },
                cause: Box::new(e),
            })?;
        }
        Ok(())
    }

    /// Draw a robot and a release from `base` (the nominal robot). Every
    /// spread is uniform. The spin's axis is uniform on the sphere: a point
    /// drawn uniformly in the unit ball (rejection from the cube), normalised.
    pub fn sample(&self, base: &RobotModel, rng: &mut ChaCha8Rng) -> (RobotModel, Release) {
        let r = *self;
        let mut model = *base;
        let spread = |v: &mut f64, s: f64, rng: &mut ChaCha8Rng| {
            if s > 0.0 {
                *v *= 1.0 + rng.random_range(-s..=s);
            }
        };
        spread(&mut model.torso.mass_kg, r.mass_spread, rng);
        spread(&mut model.legs.mass_kg, r.mass_spread, rng);
        for v in model.servos.rate_limit_rad_s.iter_mut() {
            spread(v, r.servo_limit_spread, rng);
        }
        for v in model.servos.accel_limit_rad_s2.iter_mut() {
            spread(v, r.servo_accel_spread, rng);
        }
        let roll = std::f64::consts::PI + uniform_within(r.roll_deg, rng).to_radians();
        let pitch = uniform_within(r.pitch_deg, rng).to_radians();
        let mut release = Release::paper();
        release.attitude = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), pitch)
            * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), roll);
        if r.spin_rad_s > 0.0 {
            // Uniform direction, uniform magnitude.
            release.spin_rad_s = random_axis(rng) * rng.random_range(0.0..=r.spin_rad_s);
        }
        let [h0, h1] = r.drop_height_m;
        release.com_height_m = if h1 > h0 {
            rng.random_range(h0..=h1)
        } else {
            h0
        };
        (model, release)
    }
}

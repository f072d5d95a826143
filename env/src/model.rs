//! The robot as data: masses, dimensions, servo limits and joint limits.
//!
//! [`RobotModel::paper`] is the reference robot of `docs/model.md` (the paper's
//! Section II numbers). A model can be saved to and loaded from TOML; every load
//! goes through [`RobotModel::validate`], which refuses a bad model with an error
//! that names the field and the bound before anything runs.
//!
//! Units are SI throughout: kg, m, s, rad.

use serde::{Deserialize, Serialize};
use std::f64::consts::{FRAC_PI_2, PI};
use std::path::Path;

/// A number as people read it: plain between 1e-4 and 1e6, else in
/// scientific notation (so that an error never prints 300 digits).
pub fn readable(v: f64) -> String {
    let a = v.abs();
    if a == 0.0 || (1e-4..1e6).contains(&a) || !v.is_finite() {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

/// Why a model was refused.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ModelError {
    /// A quantity outside its physical range (or not finite).
    #[error("{field} = {} must be in [{}, {}] {unit}", readable(*value), readable(*min), readable(*max))]
    OutOfBounds {
        field: &'static str,
        value: f64,
        min: f64,
        max: f64,
        unit: &'static str,
    },
    /// A joint range whose lower bound is above its upper bound.
    #[error("{field}: lower limit {lower} is above upper limit {upper}")]
    LimitOrder {
        field: &'static str,
        lower: f64,
        upper: f64,
    },
    /// The model is within its bounds, but the release spread draws robots
    /// outside them (the spread's `extreme` end).
    #[error("the preset's spread (masses and servo limits) draws robots outside the model's bounds at its {extreme} end: {cause}")]
    Spread {
        extreme: &'static str,
        cause: Box<ModelError>,
    },
    /// A value outside the range the model's geometry allows.
    #[error("{field} = {} is outside [{}, {}]", readable(*value), readable(*min), readable(*max))]
    OutOfRange {
        field: &'static str,
        value: f64,
        min: f64,
        max: f64,
    },
    /// The TOML text could not be parsed (unknown keys are refused here, by name).
    #[error("robot model TOML: {0}")]
    Toml(String),
    /// A landing gear that no robot could carry (the message names the field).
    #[error("{0}")]
    Gear(String),
    /// The file could not be read or written.
    #[error("robot model file {path}: {message}")]
    Io { path: String, message: String },
}

/// `value` within `[min, max]` (NaN never is), or the bound it breaks, by field.
pub(crate) fn within(
    field: &'static str,
    value: f64,
    [min, max]: [f64; 2],
    unit: &'static str,
) -> Result<(), ModelError> {
    if (min..=max).contains(&value) {
        Ok(())
    } else {
        Err(ModelError::OutOfBounds {
            field,
            value,
            min,
            max,
            unit,
        })
    }
}

/// A solid cylinder: the torso halves and the legs are made of these.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Cylinder {
    /// Mass in kg (for the legs: both legs of the pair together).
    pub mass_kg: f64,
    /// Radius in m.
    pub radius_m: f64,
    /// Length in m.
    pub length_m: f64,
}

/// The servo model of docs/model.md: rate commands followed with a bounded acceleration.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Servos {
    /// Acceleration limit of each joint, joint side, rad/s², in the order
    /// q2, q3, q5, q7, q9. A single number (the format before per-joint
    /// limits) is read as the same limit for every joint.
    #[serde(deserialize_with = "one_or_five")]
    pub accel_limit_rad_s2: [f64; 5],
    /// Rate limit of each servo at the servo side, rad/s, in the order
    /// servo 2, 3, 5, 7, 9.
    pub rate_limit_rad_s: [f64; 5],
    /// Leg gear: joint rate = servo rate / `leg_gear_ratio` (servos 2 and 3).
    pub leg_gear_ratio: f64,
}

/// Five numbers, or one number for all five.
fn one_or_five<'de, D: serde::Deserializer<'de>>(d: D) -> Result<[f64; 5], D::Error> {
    #[derive(Deserialize)]
    #[serde(untagged)]
    enum OneOrFive {
        One(f64),
        Five([f64; 5]),
    }
    Ok(match OneOrFive::deserialize(d)? {
        OneOrFive::One(v) => [v; 5],
        OneOrFive::Five(v) => v,
    })
}

/// Joint ranges in rad. The twists (servos 5 and 9) are continuous.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointLimits {
    /// Leg swing q2, q3: [lower, upper], rad. 0 = extended out of the belly.
    pub leg_swing_rad: [f64; 2],
    /// Waist bend q7: [lower, upper], rad. 0 = straight.
    pub waist_bend_rad: [f64; 2],
}

/// The robot: two torso halves, two leg pairs, five servos.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotModel {
    /// Each torso half (F and B are identical).
    pub torso: Cylinder,
    /// Each leg pair (Lf and Lb): two legs moving as one; `mass_kg` is the pair's.
    pub legs: Cylinder,
    pub servos: Servos,
    pub limits: JointLimits,
    /// The landing gear ([`crate::gear`]); none on `docs/model.md`'s robot.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gear: Option<crate::gear::LandingGear>,
}

impl Default for RobotModel {
    fn default() -> Self {
        Self::paper()
    }
}

impl RobotModel {
    /// The reference robot of docs/model.md (the paper's M, m, R, r, H, h).
    pub fn paper() -> Self {
        RobotModel {
            torso: Cylinder {
                mass_kg: 2.0,
                radius_m: 0.040,
                length_m: 0.150,
            },
            legs: Cylinder {
                mass_kg: 0.5,
                radius_m: 0.015,
                length_m: 0.100,
            },
            servos: Servos {
                accel_limit_rad_s2: [1000.0; 5],
                rate_limit_rad_s: [15.0; 5],
                leg_gear_ratio: 0.607,
            },
            limits: JointLimits {
                leg_swing_rad: [0.0, FRAC_PI_2],
                waist_bend_rad: [0.0, PI],
            },
            gear: None,
        }
    }

    /// The reference robot with the default landing gear
    /// ([`crate::gear::LandingGear::default_design`]).
    pub fn with_gear() -> Self {
        RobotModel {
            gear: Some(crate::gear::LandingGear::default_design()),
            ..Self::paper()
        }
    }

    /// Total mass, kg (the landing gear's included).
    pub fn total_mass_kg(&self) -> f64 {
        2.0 * (self.torso.mass_kg + crate::gear::leg_mass(self).mass_kg)
    }

    /// Gear ratio of each servo (servo rate / joint rate), order 2, 3, 5, 7, 9.
    pub fn gear_ratios(&self) -> [f64; 5] {
        let g = self.servos.leg_gear_ratio;
        [g, g, 1.0, 1.0, 1.0]
    }

    /// Rate limit of each joint at the joint side, rad/s, order 2, 3, 5, 7, 9.
    pub fn joint_rate_limits(&self) -> [f64; 5] {
        let g = self.gear_ratios();
        std::array::from_fn(|j| self.servos.rate_limit_rad_s[j] / g[j])
    }

    /// Joint ranges [lower, upper] in rad, order q2, q3, q5, q7, q9 (twists unbounded).
    pub fn joint_ranges(&self) -> [[f64; 2]; 5] {
        let free = [f64::NEG_INFINITY, f64::INFINITY];
        let l = self.limits.leg_swing_rad;
        [l, l, free, self.limits.waist_bend_rad, free]
    }

    /// Refuse a model that cannot be simulated, naming the field and the bound.
    ///
    /// Every quantity has a physical range, wide around any cat robot (a
    /// gram to a tonne, a millimetre to two metres): past it the flight is not
    /// a robot's, and at extremes (a torso of 1e160 kg) the attitude cannot be
    /// integrated in f64 at all.
    pub fn validate(&self) -> Result<(), ModelError> {
        const MASS_KG: [f64; 2] = [1e-3, 1e3];
        const SIZE_M: [f64; 2] = [1e-3, 2.0];
        within("torso.mass_kg", self.torso.mass_kg, MASS_KG, "kg")?;
        within("torso.radius_m", self.torso.radius_m, SIZE_M, "m")?;
        within("torso.length_m", self.torso.length_m, SIZE_M, "m")?;
        within("legs.mass_kg", self.legs.mass_kg, MASS_KG, "kg")?;
        within("legs.radius_m", self.legs.radius_m, SIZE_M, "m")?;
        within("legs.length_m", self.legs.length_m, SIZE_M, "m")?;
        const ACCEL_FIELDS: [&str; 5] = [
            "servos.accel_limit_rad_s2[0] (q2)",
            "servos.accel_limit_rad_s2[1] (q3)",
            "servos.accel_limit_rad_s2[2] (q5)",
            "servos.accel_limit_rad_s2[3] (q7)",
            "servos.accel_limit_rad_s2[4] (q9)",
        ];
        for (field, &v) in ACCEL_FIELDS.iter().zip(&self.servos.accel_limit_rad_s2) {
            within(field, v, [1.0, 1e6], "rad/s²")?;
        }
        let gear = self.servos.leg_gear_ratio;
        within("servos.leg_gear_ratio", gear, [1e-2, 1e2], "")?;
        const RATE_FIELDS: [&str; 5] = [
            "servos.rate_limit_rad_s[0] (servo 2)",
            "servos.rate_limit_rad_s[1] (servo 3)",
            "servos.rate_limit_rad_s[2] (servo 5)",
            "servos.rate_limit_rad_s[3] (servo 7)",
            "servos.rate_limit_rad_s[4] (servo 9)",
        ];
        for (field, &v) in RATE_FIELDS.iter().zip(&self.servos.rate_limit_rad_s) {
            within(field, v, [1e-3, 1e3], "rad/s")?;
        }
        // Legs sit inside the torso's outline: R - r is the legs' lateral offset
        // and H - r the pivot's distance from the waist.
        if self.legs.radius_m >= self.torso.radius_m {
            return Err(ModelError::OutOfRange {
                field: "legs.radius_m",
                value: self.legs.radius_m,
                min: 0.0,
                max: self.torso.radius_m,
            });
        }
        if self.legs.radius_m >= self.torso.length_m {
            return Err(ModelError::OutOfRange {
                field: "legs.radius_m",
                value: self.legs.radius_m,
                min: 0.0,
                max: self.torso.length_m,
            });
        }
        let ranges = [
            ("limits.leg_swing_rad", self.limits.leg_swing_rad, FRAC_PI_2),
            ("limits.waist_bend_rad", self.limits.waist_bend_rad, PI),
        ];
        for (field, [lo, hi], max) in ranges {
            for v in [lo, hi] {
                if !(0.0..=max).contains(&v) {
                    return Err(ModelError::OutOfRange {
                        field,
                        value: v,
                        min: 0.0,
                        max,
                    });
                }
            }
            if lo > hi {
                return Err(ModelError::LimitOrder {
                    field,
                    lower: lo,
                    upper: hi,
                });
            }
        }
        if let Some(gear) = &self.gear {
            gear.validate(self)?;
        }
        Ok(())
    }

    /// Parse and validate a model from TOML text. Unknown keys are refused.
    pub fn from_toml_str(text: &str) -> Result<Self, ModelError> {
        let model: RobotModel =
            toml::from_str(text).map_err(|e| ModelError::Toml(e.to_string()))?;
        model.validate()?;
        Ok(model)
    }

    /// The model as TOML text.
    pub fn to_toml_string(&self) -> String {
        toml::to_string_pretty(self).expect("a RobotModel always serialises")
    }

    /// Load and validate a model from a TOML file.
    pub fn load(path: &Path) -> Result<Self, ModelError> {
        let text = std::fs::read_to_string(path).map_err(|e| ModelError::Io {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        Self::from_toml_str(&text)
    }

    /// Save the model as TOML.
    pub fn save(&self, path: &Path) -> Result<(), ModelError> {
        crate::io::write_atomic(path, self.to_toml_string().as_bytes()).map_err(|e| {
            ModelError::Io {
                path: path.display().to_string(),
                message: e.to_string(),
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_model_is_valid_and_round_trips_through_toml() {
        let m = RobotModel::paper();
        m.validate().unwrap();
        let back = RobotModel::from_toml_str(&m.to_toml_string()).unwrap();
        assert_eq!(m, back);
    }

    #[test]
    fn one_acceleration_limit_for_all_joints_still_reads() {
        let text = RobotModel::paper()
            .to_toml_string()
            .replace("accel_limit_rad_s2 = [\n    1000.0,\n    1000.0,\n    1000.0,\n    1000.0,\n    1000.0,\n]", "accel_limit_rad_s2 = 800.0");
        assert!(text.contains("accel_limit_rad_s2 = 800.0"), "{text}");
        let m = RobotModel::from_toml_str(&text).unwrap();
        assert_eq!(m.servos.accel_limit_rad_s2, [800.0; 5]);
        let mut bad = RobotModel::paper();
        bad.servos.accel_limit_rad_s2[3] = 0.0;
        assert!(bad
            .validate()
            .unwrap_err()
            .to_string()
            .contains("accel_limit_rad_s2[3] (q7)"));
    }

    #[test]
    fn bad_models_are_refused_by_field() {
        let mut m = RobotModel::paper();
        m.torso.mass_kg = 0.0;
        assert!(matches!(
            m.validate(),
            Err(ModelError::OutOfBounds {
                field: "torso.mass_kg",
                ..
            })
        ));
        let mut m = RobotModel::paper();
        m.legs.radius_m = -0.01;
        assert!(matches!(
            m.validate(),
            Err(ModelError::OutOfBounds {
                field: "legs.radius_m",
                ..
            })
        ));
        let mut m = RobotModel::paper();
        m.limits.waist_bend_rad = [1.0, 0.5];
        assert!(matches!(
            m.validate(),
            Err(ModelError::LimitOrder {
                field: "limits.waist_bend_rad",
                ..
            })
        ));
        let mut m = RobotModel::paper();
        m.servos.rate_limit_rad_s[3] = f64::NAN;
        let err = m.validate().unwrap_err().to_string();
        assert!(err.contains("servo 7"), "{err}");
    }

    #[test]
    fn unphysical_models_are_refused_before_they_reach_the_solver() {
        // A torso of 1e160 kg used to hang the solver, and 1e150 kg to fly a
        // wrong flip without a word; a tiny torso was blamed on the legs with
        // a 300-digit bound.
        for mass in [1e150, 1e160, f64::INFINITY] {
            let mut m = RobotModel::paper();
            m.torso.mass_kg = mass;
            let err = m.validate().unwrap_err().to_string();
            assert!(err.starts_with("torso.mass_kg"), "{err}");
        }
        let mut m = RobotModel::paper();
        m.torso.radius_m = 1e-300;
        let err = m.validate().unwrap_err().to_string();
        assert!(err.starts_with("torso.radius_m = 1e-300"), "{err}");
        assert!(err.len() < 80, "{err}");
    }

    #[test]
    fn unknown_keys_are_refused_by_name() {
        let text = RobotModel::paper()
            .to_toml_string()
            .replace("mass_kg = 2.0", "mass_kg = 2.0\ncolour = 3");
        let err = RobotModel::from_toml_str(&text).unwrap_err().to_string();
        assert!(err.contains("colour"), "{err}");
    }
}

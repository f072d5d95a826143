//! The figures of one release as a JSON-ready report and a readable table.

use cat_env::dynamics::BODY_NAMES;
use cat_env::FlightSummary;
use serde::Serialize;
use std::fmt::Write as _;

/// The model's figures for one release (`policies eval --json`).
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct EvalReport {
    pub flip_deg: f64,
    pub tilt_front_deg: f64,
    pub tilt_back_deg: f64,
    pub energy_j: f64,
    pub w1_j: f64,
    pub w2_j: f64,
    pub w7_j: f64,
    /// Largest |L| about the centre of mass over the flight, kg m²/s.
    pub max_angular_momentum: f64,
    pub t_end_s: f64,
    /// q2, q3, q5, q7, q9 at the end, rad.
    pub joints_rad: [f64; 5],
    /// Joint rates at the end, rad/s (joint side).
    pub joint_rates_rad_s: [f64; 5],
    /// Kinetic energy in the centre-of-mass frame at the end, J.
    pub internal_kinetic_energy_j: f64,
    /// Orientation of body F in the world at the end (w, x, y, z), w ≥ 0.
    pub front_quat_wxyz: [f64; 4],
    /// Whether the flight ended at touch-down (false: free fall to a set time).
    pub touched_down: bool,
    /// Which body reached the ground first, if any.
    pub first_contact: Option<&'static str>,
    pub landing_ready: bool,
    /// Upright within 10° (both halves) and landing-ready: the model's success.
    pub success: bool,
}

impl From<&FlightSummary> for EvalReport {
    fn from(s: &FlightSummary) -> Self {
        EvalReport {
            flip_deg: s.flip_deg,
            tilt_front_deg: s.tilt_front_deg,
            tilt_back_deg: s.tilt_back_deg,
            energy_j: s.energy.total_j(),
            w1_j: s.energy.w1_j(),
            w2_j: s.energy.w2_j(),
            w7_j: s.energy.w7_j(),
            max_angular_momentum: s.max_angular_momentum,
            t_end_s: s.t_end_s,
            joints_rad: s.joints_rad,
            joint_rates_rad_s: s.joint_rates_rad_s,
            internal_kinetic_energy_j: s.internal_kinetic_energy_j,
            front_quat_wxyz: s.front_quat_wxyz,
            touched_down: s.touchdown.is_some(),
            first_contact: s.touchdown.map(|t| BODY_NAMES[t.body]),
            landing_ready: s.landing_ready,
            success: s.success(10.0),
        }
    }
}

impl EvalReport {
    /// A readable table.
    pub fn to_table(&self) -> String {
        let mut s = String::new();
        let mut row = |k: &str, v: String| {
            let _ = writeln!(s, "{k:<24} {v}");
        };
        row("flip", format!("{:.4} deg", self.flip_deg));
        row(
            "landing tilt front",
            format!("{:.4} deg", self.tilt_front_deg),
        );
        row(
            "landing tilt back",
            format!("{:.4} deg", self.tilt_back_deg),
        );
        row("energy E", format!("{:.4} J", self.energy_j));
        row("  W1 (twist 5+9)", format!("{:.4} J", self.w1_j));
        row("  W2 (legs 2+3)", format!("{:.4} J", self.w2_j));
        row("  W7 (waist 7)", format!("{:.4} J", self.w7_j));
        row("end time", format!("{:.6} s", self.t_end_s));
        row(
            "first contact",
            self.first_contact.unwrap_or("none (free fall)").to_string(),
        );
        let j = self.joints_rad.map(f64::to_degrees);
        row(
            "joints q2 q3 q5 q7 q9",
            format!(
                "{:.2} {:.2} {:.2} {:.2} {:.2} deg",
                j[0], j[1], j[2], j[3], j[4]
            ),
        );
        let r = self.joint_rates_rad_s;
        row(
            "joint rates",
            format!(
                "{:.3} {:.3} {:.3} {:.3} {:.3} rad/s",
                r[0], r[1], r[2], r[3], r[4]
            ),
        );
        row(
            "internal KE",
            format!("{:.4} J", self.internal_kinetic_energy_j),
        );
        row("landing-ready", self.landing_ready.to_string());
        row("success (10 deg)", self.success.to_string());
        row(
            "max |L|",
            format!("{:.3e} kg m^2/s", self.max_angular_momentum),
        );
        s
    }
}

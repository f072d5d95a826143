//! The paper's hand-tuned schedule and the family of schedules it belongs to.
//!
//! The model's definition, for swing angle β and leg joint rate ω_L:
//! - twist servos 5 and 9: +12.56 rad/s for t in [0, 0.5), then 0;
//! - leg joints 2 and 3: +ω_L for t in [0, β/ω_L), 0, then −ω_L for
//!   t in [0.5 − β/ω_L, 0.5), then 0 (retract, hold, extend);
//! - waist servo 7: 0 until t = 0.5, then −7.48 rad/s for [0.5, 0.64), then 0.
//!
//! [`PaperSchedule`] generalises the constants (twist rate, turning time, when
//! and how fast to unbend) so that `policies tune-paper` can search the family.

use cat_env::table::ServoTable;
use serde::{Deserialize, Serialize};

/// Why a schedule's parameters were refused.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ScheduleError {
    #[error("{field} = {value} must be {bound}")]
    Bound {
        field: &'static str,
        value: f64,
        bound: &'static str,
    },
}

/// A schedule of the paper's family. Rates are servo side except
/// `leg_rate_rad_s`, which is the legs' joint rate ω_L (the paper defines the
/// schedule by it); the leg servos turn at `leg_gear_ratio · ω_L`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PaperSchedule {
    /// Swing angle β, rad.
    pub swing_angle_rad: f64,
    /// Leg joint rate ω_L, rad/s.
    pub leg_rate_rad_s: f64,
    /// Twist servo rate of servos 5 and 9, rad/s.
    pub twist_rate_rad_s: f64,
    /// Turning time: the twist runs for [0, turn_time), the legs are back out by then, s.
    pub turn_time_s: f64,
    /// When the waist starts to unbend, s.
    pub unbend_start_s: f64,
    /// Waist servo rate while unbending (magnitude; servo 7 turns at minus this), rad/s.
    pub unbend_rate_rad_s: f64,
    /// How long the waist unbends, s.
    pub unbend_duration_s: f64,
    /// Leg gear ratio (servo rate / joint rate).
    pub leg_gear_ratio: f64,
}

impl PaperSchedule {
    /// The paper's schedule for swing angle β (rad) and leg joint rate ω_L (rad/s).
    pub fn paper(swing_angle_rad: f64, leg_rate_rad_s: f64) -> Self {
        PaperSchedule {
            swing_angle_rad,
            leg_rate_rad_s,
            twist_rate_rad_s: 12.56,
            turn_time_s: 0.5,
            unbend_start_s: 0.5,
            unbend_rate_rad_s: 7.48,
            unbend_duration_s: 0.14,
            leg_gear_ratio: 0.607,
        }
    }

    /// The paper's baseline: β = 60°, ω_L = 8 rad/s.
    pub fn baseline() -> Self {
        Self::paper(60f64.to_radians(), 8.0)
    }

    /// Check the parameters describe a schedule of the family.
    pub fn validate(&self) -> Result<(), ScheduleError> {
        let check = |field, value: f64, ok: bool, bound| {
            if ok && value.is_finite() {
                Ok(())
            } else {
                Err(ScheduleError::Bound {
                    field,
                    value,
                    bound,
                })
            }
        };
        check(
            "swing_angle_rad",
            self.swing_angle_rad,
            self.swing_angle_rad >= 0.0,
            ">= 0",
        )?;
        check(
            "leg_rate_rad_s",
            self.leg_rate_rad_s,
            self.leg_rate_rad_s > 0.0,
            "> 0",
        )?;
        check(
            "turn_time_s",
            self.turn_time_s,
            self.turn_time_s > 0.0,
            "> 0",
        )?;
        check(
            "unbend_start_s",
            self.unbend_start_s,
            self.unbend_start_s >= 0.0,
            ">= 0",
        )?;
        check(
            "unbend_duration_s",
            self.unbend_duration_s,
            self.unbend_duration_s >= 0.0,
            ">= 0",
        )?;
        check("twist_rate_rad_s", self.twist_rate_rad_s, true, "finite")?;
        check("unbend_rate_rad_s", self.unbend_rate_rad_s, true, "finite")?;
        check(
            "leg_gear_ratio",
            self.leg_gear_ratio,
            self.leg_gear_ratio > 0.0,
            "> 0",
        )?;
        let swing_time = self.swing_angle_rad / self.leg_rate_rad_s;
        check(
            "swing_angle_rad / leg_rate_rad_s",
            swing_time,
            swing_time <= 0.5 * self.turn_time_s,
            "<= turn_time_s / 2 (retraction and extension must not overlap)",
        )?;
        Ok(())
    }

    /// Servo commands at time t (servo side, rad/s, order 2, 3, 5, 7, 9).
    pub fn command_at(&self, t: f64) -> [f64; 5] {
        let swing_time = self.swing_angle_rad / self.leg_rate_rad_s;
        let leg_servo = self.leg_gear_ratio * self.leg_rate_rad_s;
        let legs = if self.swing_angle_rad == 0.0 {
            0.0
        } else if t < swing_time {
            leg_servo
        } else if t >= self.turn_time_s - swing_time && t < self.turn_time_s {
            -leg_servo
        } else {
            0.0
        };
        let twist = if t < self.turn_time_s {
            self.twist_rate_rad_s
        } else {
            0.0
        };
        let waist = if t >= self.unbend_start_s && t < self.unbend_start_s + self.unbend_duration_s
        {
            -self.unbend_rate_rad_s
        } else {
            0.0
        };
        [legs, legs, twist, waist, twist]
    }

    /// The schedule as a servo table with a row at every switch.
    pub fn to_table(&self) -> Result<ServoTable, ScheduleError> {
        self.validate()?;
        let swing_time = self.swing_angle_rad / self.leg_rate_rad_s;
        let mut times = vec![
            0.0,
            swing_time,
            self.turn_time_s - swing_time,
            self.turn_time_s,
            self.unbend_start_s,
            self.unbend_start_s + self.unbend_duration_s,
        ];
        times.sort_by(f64::total_cmp);
        times.dedup();
        let rates: Vec<[f64; 5]> = times.iter().map(|&t| self.command_at(t)).collect();
        // Drop rows that repeat the previous command.
        let mut out_t = Vec::new();
        let mut out_r: Vec<[f64; 5]> = Vec::new();
        for (t, r) in times.into_iter().zip(rates) {
            if out_r.last() != Some(&r) {
                out_t.push(t);
                out_r.push(r);
            }
        }
        Ok(ServoTable::new(out_t, out_r).expect("switch times are sorted and finite"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn baseline_table_switches_where_model_md_says() {
        let t = PaperSchedule::baseline().to_table().unwrap();
        let sw = 60f64.to_radians() / 8.0;
        let expect = [0.0, sw, 0.5 - sw, 0.5, 0.64];
        assert_eq!(t.times_s.len(), expect.len());
        for (a, b) in t.times_s.iter().zip(expect) {
            assert!((a - b).abs() < 1e-15, "{a} vs {b}");
        }
        assert!((t.rates[0][0] - 4.856).abs() < 1e-12);
        assert_eq!(t.rates[0][2], 12.56);
        assert_eq!(t.rates[3], [0.0, 0.0, 0.0, -7.48, 0.0]);
        assert_eq!(t.rates[4], [0.0; 5]);
    }

    #[test]
    fn overlapping_swing_is_refused() {
        let s = PaperSchedule::paper(1.5, 2.0);
        assert!(s.to_table().is_err());
    }
}

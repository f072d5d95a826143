//! The reward: an upright landing minus energy.
//!
//! Per control step: `−energy_per_j × ΔE`, the servo work done in the step.
//! At touch-down (terminal), with the tilts of both halves and the shape:
//! `upright × ½(cos tilt_F + cos tilt_B)` (+upright on the feet, −upright on
//! the back), `precise × ½(p(tilt_F) + p(tilt_B))` with
//! `p(t) = exp(−max(t − tolerance, 0)/scale)` for the last degrees (the
//! mean of the halves: each half earns its own share), `ready × readiness` (1 when legs and waist are within 10° of
//! landing shape, falling linearly to 0 at 180° beyond), `still × stillness`
//! (1 with every servo stopped, `s/(s + Σ|q̇|)` otherwise), `feet_first` when a leg touches first,
//! and `success` when the model's success holds. A truncated episode (no
//! landing before the time limit) gets no terminal term.
//!
//! **Why a still touch-down, not the landing in the loop.** The landing in
//! rapier costs about 56 ms per second simulated against 0.1 ms for a whole
//! flight, so a 600k-step run would spend some 18 min of its 60 s landing.
//! The touch-down state carries the outcome instead: a servo still turning at
//! touch-down is forced back by the impact, and the robot tumbles
//! (`studies/touchdown_envelope`, `docs/landing.md`). Upright and still is
//! what the held servos can stand on; the landing study says where that is
//! enough and where it is not.

use crate::metrics::LANDING_READY_DEG;

/// The model's success bound (docs/model.md): both tilts at touch-down ≤ 10°.
pub const SUCCESS_TILT_DEG: f64 = 10.0;

/// Both tilts at touch-down ≤ `tilt_deg`, and the legs landing-ready.
pub fn success_at(tilt_deg: f64, l: &TouchDownPose) -> bool {
    l.tilt_front_deg <= tilt_deg
        && l.tilt_back_deg <= tilt_deg
        && crate::metrics::landing_ready(&l.joints_rad)
}

/// Every weight of the reward, with its default and why.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RewardConfig {
    /// Per joule of servo work. 2.5/J: a joule outweighs ~1.6° of tilt near 1°, so
    /// precision stays worth paying for but wasted work is not.
    pub energy_per_j: f64,
    /// Scale of the cosine attitude term. 10: dominates energy, so upright always beats cheap.
    pub upright: f64,
    /// Scale of the precise attitude term, the mean of both halves' shares. 5:
    /// rewards the last degrees that the cosine barely sees; one half alone
    /// earns at most half of it.
    pub precise: f64,
    /// Tilt scale of the precise term, degrees. 2°: most of it is earned inside 5°.
    pub precise_scale_deg: f64,
    /// Tilt inside which the precise term is already full, degrees. 0: every
    /// fraction of a degree counts.
    #[serde(default)]
    pub precise_tolerance_deg: f64,
    /// Landing-ready shape (legs extended, waist straight). 10: extending retracted legs pays
    /// for its work many times over, so energy pressure never trades it away.
    pub ready: f64,
    /// Servos stopped at touch-down. 10: as much as the landing-ready shape,
    /// since a servo still turning is forced back by the impact and the
    /// robot tumbles (`docs/landing.md`). 0 turns it off.
    #[serde(default)]
    pub still: f64,
    /// Summed servo rate at which the still term is half, rad/s (joint side).
    /// 1 rad/s: the counter-twist of the old default policy (12.4 rad/s at
    /// touch-down) earns 7 % of it, so the pull reaches that far, and the
    /// last fraction of a rad/s still counts.
    #[serde(default = "default_still_scale")]
    pub still_scale_rad_s: f64,
    /// A leg is the first body to touch. 1: a tie-breaker toward feet-first landings.
    pub feet_first: f64,
    /// docs/model.md success (both tilts ≤ `success_tilt_deg`, landing-ready). 20: more than any
    /// energy saving is worth, so energy only ranks landings that succeed.
    pub success: f64,
    /// Tilt bound of the success bonus, degrees. 10°: the model's bound
    /// ([`SUCCESS_TILT_DEG`]). The outcome's `success` stays at the model's.
    pub success_tilt_deg: f64,
    /// With the rapier landing on ([`crate::EnvConfig::landing`]): resting on
    /// the feet at its end. 20: as much as a successful touch-down, since it is
    /// what the touch-down is for. (Servo work after touch-down costs `energy_per_j`.)
    #[serde(default = "default_on_feet")]
    pub on_feet: f64,
}

fn default_on_feet() -> f64 {
    20.0
}

fn default_still_scale() -> f64 {
    1.0
}

impl Default for RewardConfig {
    fn default() -> Self {
        RewardConfig {
            energy_per_j: 2.5,
            upright: 10.0,
            precise: 5.0,
            precise_scale_deg: 2.0,
            precise_tolerance_deg: 0.0,
            ready: 10.0,
            still: 10.0,
            still_scale_rad_s: default_still_scale(),
            feet_first: 1.0,
            success: 20.0,
            success_tilt_deg: SUCCESS_TILT_DEG,
            on_feet: default_on_feet(),
        }
    }
}

/// What the terminal reward looks at: the state at touch-down.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TouchDownPose {
    pub tilt_front_deg: f64,
    pub tilt_back_deg: f64,
    /// q2, q3, q5, q7, q9 at touch-down, rad.
    pub joints_rad: [f64; 5],
    /// Their rates at touch-down, rad/s (joint side).
    pub joint_rates_rad_s: [f64; 5],
    pub feet_first: bool,
}

impl RewardConfig {
    /// Refuse weights and scales that give no reward a trainer can use,
    /// naming the field: a weight must be finite and in [0, 1e6], a scale
    /// or a bound positive and finite.
    pub fn validate(&self) -> Result<(), String> {
        let weights = [
            ("energy_per_j", self.energy_per_j),
            ("upright", self.upright),
            ("precise", self.precise),
            ("ready", self.ready),
            ("still", self.still),
            ("feet_first", self.feet_first),
            ("success", self.success),
            ("on_feet", self.on_feet),
        ];
        for (field, v) in weights {
            if !(0.0..=1e6).contains(&v) {
                return Err(format!("reward.{field} = {v} must be in [0, 1e6]"));
            }
        }
        let scales = [
            ("precise_scale_deg", self.precise_scale_deg, 180.0),
            ("still_scale_rad_s", self.still_scale_rad_s, 1e3),
            ("success_tilt_deg", self.success_tilt_deg, 180.0),
        ];
        for (field, v, max) in scales {
            if !(v > 0.0 && v <= max) {
                return Err(format!("reward.{field} = {v} must be in (0, {max}]"));
            }
        }
        if !(0.0..=180.0).contains(&self.precise_tolerance_deg) {
            return Err(format!(
                "reward.precise_tolerance_deg = {} must be in [0, 180]",
                self.precise_tolerance_deg
            ));
        }
        Ok(())
    }

    /// The cost of `work_j` joules of servo work.
    pub fn energy_cost(&self, work_j: f64) -> f64 {
        -self.energy_per_j * work_j
    }

    /// How landing-ready a shape is: 1 within 10° of extended legs and a straight
    /// waist, falling linearly to 0 at 180° of summed excess. Linear, so that even
    /// fully retracted legs (80° + 80° of excess) feel a pull toward extending.
    pub fn readiness(joints_rad: &[f64; 5]) -> f64 {
        let excess: f64 = [joints_rad[0], joints_rad[1], joints_rad[3]]
            .iter()
            .map(|q| (q.to_degrees() - LANDING_READY_DEG).max(0.0))
            .sum();
        (1.0 - excess / 180.0).max(0.0)
    }

    /// How still the servos are: 1 when stopped, `s/(s + Σ|q̇|)` otherwise
    /// (`s` = `still_scale_rad_s`). Never flat, so a fast servo still feels
    /// the pull.
    pub fn stillness(&self, joint_rates_rad_s: &[f64; 5]) -> f64 {
        let sum: f64 = joint_rates_rad_s.iter().map(|q| q.abs()).sum();
        self.still_scale_rad_s / (self.still_scale_rad_s + sum)
    }

    /// Whether a landing earns the success bonus: the model's success with
    /// the bonus's bound, `success_tilt_deg`.
    pub fn is_success(&self, l: &TouchDownPose) -> bool {
        success_at(self.success_tilt_deg, l)
    }

    /// The terminal reward at touch-down.
    pub fn terminal(&self, l: &TouchDownPose) -> f64 {
        let (tf, tb) = (l.tilt_front_deg, l.tilt_back_deg);
        let cos = 0.5 * (tf.to_radians().cos() + tb.to_radians().cos());
        let precise_of =
            |t: f64| (-(t - self.precise_tolerance_deg).max(0.0) / self.precise_scale_deg).exp();
        let precise_share = 0.5 * (precise_of(tf) + precise_of(tb));
        self.upright * cos
            + self.precise * precise_share
            + self.ready * Self::readiness(&l.joints_rad)
            + self.still * self.stillness(&l.joint_rates_rad_s)
            + if l.feet_first { self.feet_first } else { 0.0 }
            + if self.is_success(l) {
                self.success
            } else {
                0.0
            }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn upright_and_cheap_beats_upright_and_costly_beats_on_its_side_or_back() {
        let r = RewardConfig::default();
        let landing = |tilt: f64, ready: bool| TouchDownPose {
            tilt_front_deg: tilt,
            tilt_back_deg: tilt,
            joints_rad: if ready {
                [0.0; 5]
            } else {
                [1.2, 1.2, 0.0, 1.0, 0.0]
            },
            joint_rates_rad_s: [0.0; 5],
            feet_first: tilt < 45.0,
        };
        let total = |l: &TouchDownPose, e: f64| r.terminal(l) + r.energy_cost(e);
        let cheap = total(&landing(1.0, true), 2.0);
        let costly = total(&landing(1.0, true), 6.0);
        let side_free = total(&landing(90.0, true), 0.0);
        let back_free = total(&landing(180.0, false), 0.0);
        assert!(cheap > costly, "{cheap} vs {costly}");
        assert!(costly > side_free, "{costly} vs {side_free}");
        assert!(side_free > back_free);
        // Precise beats merely upright.
        assert!(total(&landing(0.5, true), 3.0) > total(&landing(8.0, true), 3.0));
        // A costly success beats a cheap landing with one half tipped over.
        let tipped = TouchDownPose {
            tilt_front_deg: 0.1,
            tilt_back_deg: 45.0,
            joints_rad: [0.0; 5],
            joint_rates_rad_s: [0.0; 5],
            feet_first: true,
        };
        assert!(total(&landing(1.0, true), 6.0) > r.terminal(&tipped) + r.energy_cost(0.5));
    }

    #[test]
    fn the_precise_term_is_the_mean_of_both_halves_shares() {
        let r = RewardConfig {
            upright: 0.0,
            ready: 0.0,
            still: 0.0,
            feet_first: 0.0,
            success: 0.0,
            ..RewardConfig::default()
        };
        let pose = |tf: f64, tb: f64| TouchDownPose {
            tilt_front_deg: tf,
            tilt_back_deg: tb,
            joints_rad: [0.0; 5],
            joint_rates_rad_s: [0.0; 5],
            feet_first: false,
        };
        let p = |t: f64| (-t / r.precise_scale_deg).exp();
        // One half perfect, the other far off: half the term, not none of it.
        let one_half = r.terminal(&pose(0.0, 90.0));
        assert!((one_half - r.precise * 0.5 * (1.0 + p(90.0))).abs() < 1e-12);
        assert!(one_half > 0.49 * r.precise && one_half < 0.51 * r.precise);
        // Swapping the halves changes nothing; both perfect earn it all.
        assert_eq!(r.terminal(&pose(3.0, 1.0)), r.terminal(&pose(1.0, 3.0)));
        assert!((r.terminal(&pose(0.0, 0.0)) - r.precise).abs() < 1e-12);
    }

    #[test]
    fn a_still_touch_down_beats_a_turning_one_and_the_pull_reaches_fast_servos() {
        let r = RewardConfig::default();
        let pose = |rates: [f64; 5]| TouchDownPose {
            tilt_front_deg: 0.5,
            tilt_back_deg: 0.5,
            joints_rad: [0.0; 5],
            joint_rates_rad_s: rates,
            feet_first: true,
        };
        let still = r.terminal(&pose([0.0; 5]));
        let slow = r.terminal(&pose([0.0, 0.0, 0.5, 0.0, -0.5]));
        let fast = r.terminal(&pose([0.0, 0.0, 0.7, 0.0, -12.4]));
        let faster = r.terminal(&pose([0.0, 0.0, 0.7, 0.0, -14.0]));
        // Stopped earns the whole term; one rad/s in all, half of it.
        assert!(
            (still - slow - 0.5 * r.still).abs() < 1e-12,
            "{still} {slow}"
        );
        assert!(slow > fast && fast > faster);
        // The sign of a rate does not matter.
        assert_eq!(slow, r.terminal(&pose([0.0, 0.0, -0.5, 0.0, 0.5])));
        // Off, the rates change nothing.
        let off = RewardConfig { still: 0.0, ..r };
        assert_eq!(off.terminal(&pose([0.0; 5])), off.terminal(&pose([9.0; 5])));
    }
}

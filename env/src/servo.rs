//! The servo model of docs/model.md, solved exactly.
//!
//! Each joint rate follows its command (joint side, already clipped to the rate
//! limit) with acceleration bounded by `α_max`; moving toward a joint limit the
//! rate is capped at `sqrt(2 α_max d)`, `d` the distance left, so the joint comes
//! to rest on the limit. Under this model every joint moves in *phases* of
//! constant acceleration (+α, −α or 0), and the end of each phase can be computed
//! in closed form. The integrator in [`crate::flight`] puts a step boundary on
//! every phase end, so the shape trajectory q(t) it feeds the dynamics is exact
//! (piecewise quadratic in t).

/// How a phase ends, and what is exactly known at its end.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PhaseEnd {
    /// The rate reaches the command: snap the rate to it.
    ReachCommand,
    /// The rate meets the limit-approach cap `sqrt(2 α d)`; from here it follows it.
    ReachCap,
    /// The joint comes to rest on its limit: snap angle to the limit, rate to 0.
    RestOnLimit,
    /// The rate passes through zero (a reversal): snap the rate to 0.
    RateZero,
    /// Nothing happens until the command changes.
    Never,
}

/// One phase of constant joint acceleration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Phase {
    /// Joint acceleration during the phase, rad/s².
    pub accel: f64,
    /// How long the phase lasts, s (infinite for [`PhaseEnd::Never`]).
    pub duration: f64,
    pub end: PhaseEnd,
}

/// One joint's angle (rad) and rate (rad/s), joint side.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JointState {
    pub angle: f64,
    pub rate: f64,
}

/// Rates below this (rad/s) count as zero when a phase is classified.
const RATE_EPS: f64 = 1e-12;

impl JointState {
    /// The phase the joint is in now, under `command` (joint side, rad/s, within the
    /// rate limit), with joint range `[lower, upper]` (infinite for a twist).
    pub fn phase(&self, command: f64, range: [f64; 2], accel_limit: f64) -> Phase {
        let (q, v) = (self.angle, self.rate);
        // Mirror a downward motion into an upward one: u ≥ 0 toward limit distance d.
        let up = if v > RATE_EPS {
            true
        } else if v < -RATE_EPS {
            false
        } else if command > RATE_EPS {
            true
        } else if command < -RATE_EPS {
            false
        } else {
            let accel = if v == 0.0 {
                0.0
            } else {
                -v.signum() * accel_limit
            };
            let duration = v.abs() / accel_limit;
            return if v == 0.0 {
                Phase {
                    accel: 0.0,
                    duration: f64::INFINITY,
                    end: PhaseEnd::Never,
                }
            } else {
                Phase {
                    accel,
                    duration,
                    end: PhaseEnd::RateZero,
                }
            };
        };
        let s = if up { 1.0 } else { -1.0 };
        let (u, c) = (s * v, s * command);
        let d = if up { range[1] - q } else { q - range[0] }.max(0.0);
        let a = accel_limit;
        let on_cap = |u: f64| u * u >= 2.0 * a * d * (1.0 - 1e-12) - 1e-18;
        // Time until an accelerating (+a) or cruising joint meets the cap.
        let t_cap_accel = ((0.5 * (u * u + 2.0 * a * d)).sqrt() - u) / a;
        let t_cap_cruise = (d - u * u / (2.0 * a)) / u;
        let cruising = (c - u).abs() <= RATE_EPS && u > RATE_EPS;
        // Meeting the cap within a nanosecond counts as being on it. A shorter
        // "reach the cap" phase can move the angle by less than its last bit
        // (2.3e-5 rad/s for 2e-12 s, next to π/2), and would repeat for ever;
        // skipping it moves the joint by at most 25 rad/s × 1 ns.
        const NOW_S: f64 = 1e-9;
        let meets_cap_now =
            (c > u + RATE_EPS && t_cap_accel <= NOW_S) || (cruising && t_cap_cruise <= NOW_S);
        let (accel, duration, end) = if d.is_finite() && (on_cap(u) || meets_cap_now) {
            // On the cap curve (or at rest on the limit): decelerate onto the limit.
            if u <= RATE_EPS && d <= 1e-15 {
                // At rest on the limit, commanded into it: stay.
                (0.0, f64::INFINITY, PhaseEnd::Never)
            } else {
                (-a, u.max(0.0) / a, PhaseEnd::RestOnLimit)
            }
        } else {
            if c > u + RATE_EPS {
                let t_cmd = (c - u) / a;
                if t_cap_accel < t_cmd {
                    (a, t_cap_accel.max(0.0), PhaseEnd::ReachCap)
                } else {
                    (a, t_cmd, PhaseEnd::ReachCommand)
                }
            } else if c < u - RATE_EPS {
                if c < 0.0 {
                    (-a, u / a, PhaseEnd::RateZero)
                } else {
                    (-a, (u - c) / a, PhaseEnd::ReachCommand)
                }
            } else if u > RATE_EPS && d.is_finite() {
                (0.0, t_cap_cruise, PhaseEnd::ReachCap)
            } else {
                (0.0, f64::INFINITY, PhaseEnd::Never)
            }
        };
        Phase {
            accel: s * accel,
            duration,
            end,
        }
    }

    /// Where the joint is `dt` seconds into a phase of acceleration `accel`.
    #[inline]
    pub fn after(&self, accel: f64, dt: f64) -> JointState {
        JointState {
            angle: self.angle + self.rate * dt + 0.5 * accel * dt * dt,
            rate: self.rate + accel * dt,
        }
    }

    /// The state at the end of `phase`, with the exactly known quantities snapped.
    pub fn finish(&self, phase: &Phase, command: f64, range: [f64; 2]) -> JointState {
        let mut next = self.after(phase.accel, phase.duration);
        match phase.end {
            PhaseEnd::ReachCommand => next.rate = command,
            PhaseEnd::RateZero => next.rate = 0.0,
            PhaseEnd::RestOnLimit => {
                next.rate = 0.0;
                next.angle = if phase.accel < 0.0 {
                    range[1]
                } else {
                    range[0]
                };
            }
            PhaseEnd::ReachCap | PhaseEnd::Never => {}
        }
        next
    }
}

impl JointState {
    /// The state `t` seconds later under a constant `command`, through as many
    /// phases as that takes (exact; a phase change needs at most a few per call).
    pub fn run(&self, command: f64, range: [f64; 2], accel_limit: f64, mut t: f64) -> JointState {
        let mut s = *self;
        // Every phase either ends the motion or hands over to one of finitely many
        // others: a constant command settles within four phases.
        for _ in 0..16 {
            let p = s.phase(command, range, accel_limit);
            if p.duration >= t {
                return s.after(p.accel, t);
            }
            t -= p.duration;
            s = s.finish(&p, command, range);
        }
        panic!("servo phases do not settle: {self:?} under {command} rad/s in {range:?}");
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const A: f64 = 1000.0;
    const FREE: [f64; 2] = [f64::NEG_INFINITY, f64::INFINITY];

    fn run(s: JointState, cmd: f64, range: [f64; 2], t: f64) -> JointState {
        s.run(cmd, range, A, t)
    }

    #[test]
    fn a_joint_a_rounding_error_short_of_its_cap_still_comes_to_rest() {
        // Found by the robust oracle: 2.7e-13 rad below π/2, cruising at the
        // cap's own rate; the "reach the cap" phase was 2.3e-12 s long and did
        // not move the angle, so the flight never advanced.
        let range = [0.0, std::f64::consts::FRAC_PI_2];
        let s = JointState {
            angle: 1.5707963267946268,
            rate: 2.322634946272896e-5,
        };
        let p = s.phase(s.rate, range, A);
        assert!(p.duration > 1e-9 || p.end == PhaseEnd::RestOnLimit, "{p:?}");
        let end = s.run(s.rate, range, A, 0.01);
        assert_eq!(end.angle, range[1]);
        assert_eq!(end.rate, 0.0);
    }

    #[test]
    fn ramp_then_cruise_ends_v_over_alpha_late() {
        // A move of v for T ends where the ideal one would, v/α later.
        let s = run(JointState::default(), 8.0, FREE, 0.1);
        let s = run(s, 0.0, FREE, 0.5);
        assert!((s.angle - 0.8).abs() < 1e-12, "{}", s.angle);
        assert_eq!(s.rate, 0.0);
    }

    #[test]
    fn comes_to_rest_on_the_limit_without_impact() {
        let range = [0.0, 1.0];
        let mut s = JointState::default();
        let mut peak_over: f64 = 0.0;
        for _ in 0..1000 {
            s = run(s, 20.0, range, 0.001);
            let d = range[1] - s.angle;
            peak_over = peak_over.max(s.rate * s.rate - 2.0 * A * d.max(0.0));
        }
        assert_eq!(s.angle, 1.0);
        assert_eq!(s.rate, 0.0);
        assert!(peak_over < 1e-9, "rate above the cap by {peak_over}");
    }

    #[test]
    fn reversal_mid_ramp_turns_at_once() {
        let s = run(JointState::default(), 10.0, FREE, 0.005); // 5 rad/s up
        assert!((s.rate - 5.0).abs() < 1e-12);
        let s2 = run(s, -10.0, FREE, 0.005);
        assert!((s2.rate - 0.0).abs() < 1e-12);
        let s3 = run(s, -10.0, FREE, 0.015);
        assert!((s3.rate + 10.0).abs() < 1e-12);
    }

    #[test]
    fn states_on_the_cap_within_rounding_make_progress() {
        // Angles a few ulps either side of the cap curve, accelerating or cruising.
        let range = [0.0, 1.0];
        for v in [0.3, 5.0, 14.0] {
            let d = v * v / (2.0 * A);
            let mut q: f64 = 1.0 - d;
            for _ in 0..8 {
                q = f64::from_bits(q.to_bits() - 1);
            }
            for _ in 0..16 {
                for cmd in [v, v + 3.0, 24.0] {
                    let s = JointState { angle: q, rate: v };
                    let p = s.phase(cmd, range, A);
                    assert!(
                        p.duration > 0.0 || p.end == PhaseEnd::RestOnLimit,
                        "{s:?} {cmd}: {p:?}"
                    );
                    let end = run(s, cmd, range, 0.1);
                    assert_eq!(end.angle, 1.0);
                }
                q = f64::from_bits(q.to_bits() + 1);
            }
        }
    }

    #[test]
    fn command_into_a_limit_at_rest_stays() {
        let s = JointState {
            angle: 0.0,
            rate: 0.0,
        };
        let s = run(s, -5.0, [0.0, 1.0], 0.3);
        assert_eq!(s, JointState::default());
    }
}

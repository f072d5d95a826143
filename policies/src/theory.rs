//! The paper's closed-form Section II model, for comparison with the exact one.
//!
//! Eq. (14) and (15) are fits for the default robot at a 60° bend (θ = 30°);
//! eq. (16) combines them into the turning rate R_t of eq. (3).

/// Eq. (14): I_s, each half about its own axis, kg m².
pub fn eq14_is(beta_rad: f64) -> f64 {
    let c = beta_rad.cos();
    (1.6 * c * c + 2.8 * c + 3.5) * 1e-3
}

/// Eq. (15): I, each half about the line through both halves' centres of mass, kg m².
pub fn eq15_i(beta_rad: f64) -> f64 {
    let c = (std::f64::consts::FRAC_PI_6 - beta_rad).cos();
    (1.4 * c * c + 3.1 * c + 5.1) * 1e-3
}

/// Eq. (16): turning rate R_t = 1 − (I_s / I) cos θ, θ = 30°.
pub fn eq16_turning_rate(beta_rad: f64) -> f64 {
    1.0 - eq14_is(beta_rad) / eq15_i(beta_rad) * (3f64.sqrt() / 2.0)
}

/// The flip the closed form predicts for legs held at β throughout a twist of
/// `twist_rad` (the paper's schedule twists 12.56 rad/s × 0.5 s = 6.28 rad), degrees.
pub fn eq16_flip_deg(beta_rad: f64, twist_rad: f64) -> f64 {
    (eq16_turning_rate(beta_rad) * twist_rad).to_degrees()
}

/// The paper's ADAMS figures quoted in its text (Section III.B).
pub mod adams {
    /// Flip at β = 0° and 90° (8 rad/s legs), degrees.
    pub const FLIP_BETA_0_DEG: f64 = 102.0;
    pub const FLIP_BETA_90_DEG: f64 = 210.0;
    /// Flip at the baseline β = 60°, 8 rad/s, degrees.
    pub const FLIP_BETA_60_DEG: f64 = 184.0;
    /// Flip at β = 60° for legs at 8 and 20 rad/s, degrees.
    pub const FLIP_RATE_8_DEG: f64 = 183.0;
    pub const FLIP_RATE_20_DEG: f64 = 184.2;
    /// Energy at β = 60° is the lowest, 31.1 % below no swing.
    pub const ENERGY_SAVING_BETA_60: f64 = 0.311;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closed_form_turning_rate_grows_with_swing() {
        let r: Vec<f64> = (0..=9)
            .map(|k| eq16_turning_rate((10.0 * k as f64).to_radians()))
            .collect();
        assert!(r.windows(2).all(|w| w[1] > w[0]), "{r:?}");
        assert!((r[6] - 0.4805).abs() < 1e-3);
    }
}

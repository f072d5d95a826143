//! Searching for cheap successful schedules by sep-CMA-ES: the cost, the
//! optimiser, and `tune-paper` (the paper's family). `optimize` (the
//! open-loop table itself) is [`crate::optimize`].
//!
//! sep-CMA-ES (Ros & Hansen 2008) is CMA-ES with a diagonal covariance: linear
//! cost per sample, so it scales to the 160 numbers of a 20 ms table. It is a
//! page of code, written here rather than pulling in a crate that wants LAPACK.
//!
//! Both searches minimise E plus a penalty for missing success (docs/model.md: both
//! tilts within the bound and landing-ready at touch-down, in the 2 m drop);
//! only penalty-free candidates are ever reported as the best.

use crate::paper::PaperSchedule;
use cat_env::metrics::LANDING_READY_DEG;
use cat_env::table::ServoTable;
use cat_env::table::{fly_table, Ending};
use cat_env::{FlightSummary, Release, RobotModel};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use rayon::prelude::*;

/// Penalty per degree of constraint violation, J/°.
const PENALTY_J_PER_DEG: f64 = 0.5;

/// How far a flight is from success, degrees summed over the violated bounds.
pub fn violation_deg(s: &FlightSummary, tilt_deg: f64) -> f64 {
    violation_with_margin(s, tilt_deg, 0.0)
}

/// [`violation_deg`] with every bound tightened by `margin_deg`.
fn violation_with_margin(s: &FlightSummary, tilt_deg: f64, margin_deg: f64) -> f64 {
    let over = |v: f64, bound: f64| (v - bound + margin_deg).max(0.0);
    let j = s.joints_rad.map(f64::to_degrees);
    let not_landed = if s.touchdown.is_some() { 0.0 } else { 180.0 };
    over(s.tilt_front_deg, tilt_deg)
        + over(s.tilt_back_deg, tilt_deg)
        + over(j[0], LANDING_READY_DEG)
        + over(j[1], LANDING_READY_DEG)
        + over(j[3], LANDING_READY_DEG)
        + not_landed
}

/// The searches aim this far inside every bound, degrees, so that what they
/// report meets the bound itself rather than sitting on it.
const MARGIN_DEG: f64 = 0.01;

/// The cost the searches minimise: E, J, plus the penalty (with the margin).
pub fn cost(s: &FlightSummary, tilt_deg: f64) -> f64 {
    s.energy.total_j() + PENALTY_J_PER_DEG * violation_with_margin(s, tilt_deg, MARGIN_DEG)
}

/// Separable CMA-ES, minimising.
pub struct SepCmaEs {
    pub mean: Vec<f64>,
    pub sigma: f64,
    diag: Vec<f64>,
    p_sigma: Vec<f64>,
    p_c: Vec<f64>,
    weights: Vec<f64>,
    pub lambda: usize,
    mu_eff: f64,
    c_sigma: f64,
    d_sigma: f64,
    c_c: f64,
    c_1: f64,
    c_mu: f64,
    chi_n: f64,
    generation: u32,
    rng: ChaCha8Rng,
}

impl SepCmaEs {
    /// The default population, 4 + ⌊3 ln n⌋.
    pub fn new(mean: Vec<f64>, sigma: f64, seed: u64) -> Self {
        let lambda = 4 + (3.0 * (mean.len() as f64).ln()).floor() as usize;
        Self::with_population(mean, sigma, seed, lambda)
    }

    /// A population of `lambda` (IPOP's restarts double it).
    pub fn with_population(mean: Vec<f64>, sigma: f64, seed: u64, lambda: usize) -> Self {
        let n = mean.len() as f64;
        let lambda = lambda.max(4);
        let mu = lambda / 2;
        let raw: Vec<f64> = (0..mu)
            .map(|i| (mu as f64 + 0.5).ln() - ((i + 1) as f64).ln())
            .collect();
        let sum: f64 = raw.iter().sum();
        let weights: Vec<f64> = raw.iter().map(|w| w / sum).collect();
        let mu_eff = 1.0 / weights.iter().map(|w| w * w).sum::<f64>();
        let c_sigma = (mu_eff + 2.0) / (n + mu_eff + 5.0);
        let d_sigma = 1.0 + 2.0 * (((mu_eff - 1.0) / (n + 1.0)).sqrt() - 1.0).max(0.0) + c_sigma;
        let c_c = (4.0 + mu_eff / n) / (n + 4.0 + 2.0 * mu_eff / n);
        // Diagonal learning rates may be (n + 2) / 3 times larger (Ros & Hansen).
        let sep = (n + 2.0) / 3.0;
        let c_1 = (sep * 2.0 / ((n + 1.3).powi(2) + mu_eff)).min(1.0);
        let c_mu = (sep * 2.0 * (mu_eff - 2.0 + 1.0 / mu_eff) / ((n + 2.0).powi(2) + mu_eff))
            .min(1.0 - c_1);
        SepCmaEs {
            diag: vec![1.0; mean.len()],
            p_sigma: vec![0.0; mean.len()],
            p_c: vec![0.0; mean.len()],
            mean,
            sigma,
            weights,
            lambda,
            mu_eff,
            c_sigma,
            d_sigma,
            c_c,
            c_1,
            c_mu,
            chi_n: n.sqrt() * (1.0 - 1.0 / (4.0 * n) + 1.0 / (21.0 * n * n)),
            generation: 0,
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }

    /// λ new candidates.
    pub fn ask(&mut self) -> Vec<Vec<f64>> {
        (0..self.lambda)
            .map(|_| {
                self.mean
                    .iter()
                    .zip(&self.diag)
                    .map(|(m, c)| {
                        let z: f64 = StandardNormal.sample(&mut self.rng);
                        m + self.sigma * c.sqrt() * z
                    })
                    .collect()
            })
            .collect()
    }

    /// Update from the candidates of the last `ask` and their costs.
    #[allow(clippy::needless_range_loop)] // one index over several vectors reads like the paper's formulas
    pub fn tell(&mut self, candidates: &[Vec<f64>], costs: &[f64]) {
        let n = self.mean.len();
        let mut order: Vec<usize> = (0..candidates.len()).collect();
        order.sort_by(|&a, &b| costs[a].total_cmp(&costs[b]));
        let ys: Vec<Vec<f64>> = order[..self.weights.len()]
            .iter()
            .map(|&k| {
                (0..n)
                    .map(|i| (candidates[k][i] - self.mean[i]) / self.sigma)
                    .collect()
            })
            .collect();
        let y_w: Vec<f64> = (0..n)
            .map(|i| self.weights.iter().zip(&ys).map(|(w, y)| w * y[i]).sum())
            .collect();
        for i in 0..n {
            self.mean[i] += self.sigma * y_w[i];
        }
        let cs = (self.c_sigma * (2.0 - self.c_sigma) * self.mu_eff).sqrt();
        for i in 0..n {
            self.p_sigma[i] =
                (1.0 - self.c_sigma) * self.p_sigma[i] + cs * y_w[i] / self.diag[i].sqrt();
        }
        let ps_norm = self.p_sigma.iter().map(|p| p * p).sum::<f64>().sqrt();
        self.generation += 1;
        let h_sigma = ps_norm
            / (1.0 - (1.0 - self.c_sigma).powi(2 * self.generation as i32)).sqrt()
            < (1.4 + 2.0 / (n as f64 + 1.0)) * self.chi_n;
        let hs = if h_sigma { 1.0 } else { 0.0 };
        let cc = (self.c_c * (2.0 - self.c_c) * self.mu_eff).sqrt();
        for i in 0..n {
            self.p_c[i] = (1.0 - self.c_c) * self.p_c[i] + hs * cc * y_w[i];
            let rank_mu: f64 = self
                .weights
                .iter()
                .zip(&ys)
                .map(|(w, y)| w * y[i] * y[i])
                .sum();
            self.diag[i] = (1.0 - self.c_1 - self.c_mu) * self.diag[i]
                + self.c_1
                    * (self.p_c[i] * self.p_c[i]
                        + (1.0 - hs) * self.c_c * (2.0 - self.c_c) * self.diag[i])
                + self.c_mu * rank_mu;
        }
        self.sigma *= ((self.c_sigma / self.d_sigma) * (ps_norm / self.chi_n - 1.0))
            .exp()
            .min(1e3);
    }
}

/// Settings of `tune-paper`.
#[derive(Debug, Clone, Copy)]
pub struct TuneConfig {
    /// Success bound on both landing tilts, degrees.
    pub tilt_deg: f64,
    pub restarts: usize,
    pub evals_per_restart: usize,
    pub seed: u64,
    pub max_step_s: f64,
    /// The release to search for (the model's 2 m drop by default).
    pub release: Release,
}

impl Default for TuneConfig {
    fn default() -> Self {
        TuneConfig {
            tilt_deg: 1.0,
            restarts: 12,
            evals_per_restart: 1500,
            seed: 0,
            max_step_s: cat_env::flight::DEFAULT_MAX_STEP_S,
            release: Release::paper(),
        }
    }
}

/// The best schedule a search found.
#[derive(Debug, Clone)]
pub struct Found<S> {
    pub schedule: S,
    pub table: ServoTable,
    pub summary: FlightSummary,
    /// Whether it meets the success bound (false: the least-violating one found).
    pub feasible: bool,
    pub evaluations: usize,
    /// The best cost (E plus the penalty, J) against the evaluations so far,
    /// a point a generation: the search's convergence.
    pub convergence: Vec<(usize, f64)>,
}

/// The paper family's parameters from a point of the unit box.
pub fn paper_family(model: &RobotModel, x: &[f64]) -> PaperSchedule {
    let u = |i: usize| x[i].clamp(0.0, 1.0);
    let leg_max = model.joint_rate_limits()[0];
    let servo_max = model.servos.rate_limit_rad_s[2];
    let waist_max = model.servos.rate_limit_rad_s[3];
    let turn_time = 0.1 + 0.55 * u(3);
    let leg_rate = 1.0 + (leg_max - 1.0) * u(1);
    // The swing must fit twice into the turning time.
    let beta = (u(0) * std::f64::consts::FRAC_PI_2).min(0.5 * turn_time * leg_rate);
    let unbend_rate = 1.0 + (waist_max - 1.0) * u(5);
    let bend = Release::paper().shape_rad[3];
    PaperSchedule {
        swing_angle_rad: beta,
        leg_rate_rad_s: leg_rate,
        twist_rate_rad_s: servo_max * u(2),
        turn_time_s: turn_time,
        unbend_start_s: 0.65 * u(4),
        unbend_rate_rad_s: unbend_rate,
        unbend_duration_s: bend / unbend_rate,
        leg_gear_ratio: model.servos.leg_gear_ratio,
    }
}

/// `table` flown from `release` to touch-down.
pub(crate) fn drop_summary(
    model: &RobotModel,
    table: &ServoTable,
    max_step_s: f64,
    release: &Release,
) -> FlightSummary {
    fly_table(model, release, table, Ending::DROP, max_step_s)
        .expect("a checked model and table fly")
        .0
}

/// Run a CMA-ES from `x0` with `sigma0` for `evals` evaluations; returns the
/// best (cost, x) seen and the count of evaluations.
pub(crate) fn minimise<F>(
    x0: Vec<f64>,
    sigma0: f64,
    evals: usize,
    seed: u64,
    f: F,
    mut progress: impl FnMut(usize, f64),
) -> (f64, Vec<f64>, usize)
where
    F: Fn(&[f64]) -> f64 + Sync,
{
    let mut es = SepCmaEs::new(x0.clone(), sigma0, seed);
    let mut best = (f(&x0), x0);
    let mut used = 1;
    while used + es.lambda <= evals.max(es.lambda + 1) {
        let cands = es.ask();
        let costs: Vec<f64> = cands.par_iter().map(|c| f(c)).collect();
        used += cands.len();
        for (c, &v) in cands.iter().zip(&costs) {
            if v < best.0 {
                best = (v, c.clone());
            }
        }
        progress(used, best.0);
        es.tell(&cands, &costs);
        if es.sigma < 1e-9 {
            break;
        }
    }
    (best.0, best.1, used)
}

/// Search the paper's family (β, ω_L, twist rate, turning time, when and how
/// fast to unbend) for the cheapest successful landing, with restarts.
pub fn tune_paper(model: &RobotModel, cfg: &TuneConfig) -> anyhow::Result<Found<PaperSchedule>> {
    let eval = |x: &[f64]| -> f64 {
        match paper_family(model, x).to_table() {
            Ok(t) => cost(
                &drop_summary(model, &t, cfg.max_step_s, &cfg.release),
                cfg.tilt_deg,
            ),
            Err(_) => f64::INFINITY,
        }
    };
    let mut best: Option<(f64, Vec<f64>)> = None;
    let mut total = 0;
    let mut convergence: Vec<(usize, f64)> = Vec::new();
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed);
    for r in 0..cfg.restarts.max(1) {
        // First restart from the paper's own schedule, the rest from random points.
        let x0: Vec<f64> = if r == 0 {
            paper_point_in_box(model)
        } else {
            (0..6)
                .map(|_| rand::Rng::random_range(&mut rng, 0.05..0.95))
                .collect()
        };
        let (c, x, used) = minimise(
            x0,
            0.2,
            cfg.evals_per_restart,
            cfg.seed.wrapping_add(r as u64),
            eval,
            |n, c| {
                let so_far = convergence.last().map_or(f64::INFINITY, |p| p.1);
                convergence.push((total + n, c.min(so_far)));
            },
        );
        total += used;
        if best.as_ref().is_none_or(|b| c < b.0) {
            best = Some((c, x));
        }
    }
    let (_, x) = best.expect("at least one restart");
    let schedule = paper_family(model, &x);
    let table = schedule.to_table()?;
    let summary = drop_summary(model, &table, cfg.max_step_s, &cfg.release);
    Ok(Found {
        schedule,
        feasible: violation_deg(&summary, cfg.tilt_deg) == 0.0,
        table,
        summary,
        evaluations: total,
        convergence,
    })
}

/// The paper's baseline schedule as a point of the unit box of [`paper_family`].
fn paper_point_in_box(model: &RobotModel) -> Vec<f64> {
    let p = PaperSchedule::baseline();
    let leg_max = model.joint_rate_limits()[0];
    vec![
        p.swing_angle_rad / std::f64::consts::FRAC_PI_2,
        (p.leg_rate_rad_s - 1.0) / (leg_max - 1.0),
        p.twist_rate_rad_s / model.servos.rate_limit_rad_s[2],
        (p.turn_time_s - 0.1) / 0.55,
        p.unbend_start_s / 0.65,
        (p.unbend_rate_rad_s - 1.0) / (model.servos.rate_limit_rad_s[3] - 1.0),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sep_cma_es_minimises_a_shifted_ellipsoid() {
        let f = |x: &[f64]| {
            x.iter()
                .enumerate()
                .map(|(i, v)| (i + 1) as f64 * (v - 0.3).powi(2))
                .sum::<f64>()
        };
        let (c, x, _) = minimise(vec![2.0; 10], 1.0, 20_000, 1, f, |_, _| {});
        assert!(c < 1e-10, "{c} at {x:?}");
    }
}

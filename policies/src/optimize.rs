//! `optimize`: the cheapest successful open-loop servo table, by sep-CMA-ES
//! on the table itself.
//!
//! From nothing ([`optimize_from_nothing`]), in two phases:
//! 1. **Restarts on a smooth table.** Each servo's rate is a piecewise-linear
//!    curve through a few knots over the fall ([`knot_table`]: 5, 6 or 7
//!    knots, 25 to 35 numbers in units of the rate limits). Every restart
//!    starts from still servos (all zero) with its own seed; the flip has
//!    many local optima (which way to twist, whether to swing the legs), and
//!    independent restarts are what finds the good ones. A restart ends when
//!    it stalls, or early when after [`RACE_AFTER_EVALS`] evaluations it is
//!    still [`RACE_FACTOR`] times worse than the best so far.
//! 2. **Polish on the full table.** sep-CMA-ES on every row's five rates
//!    (a row every 20 ms), from the best smooth table.
//!
//! From a given table ([`optimize_table`], `--start`), only the polish runs.
//!
//! With `land` (`--land`), the table must also leave the robot ready to
//! stand: the servos stopped at touch-down (each joint's rate counts
//! [`LAND_PENALTY_J_PER_RAD_S`] against it), so that with zero angular
//! momentum the whole robot arrives still. [`land_in_rapier`] then lands the
//! table's flight in rapier for [`LAND_DURATION_S`] to check that it ends on
//! its feet, at the landing's default servo torque.
//! Every evaluation is one exact flight of the release to touch-down (about
//! 0.1 ms); the costs of a generation are computed in parallel and used in
//! order, so a seed gives the same table on any number of threads.

use crate::search::{cost, drop_summary, minimise, violation_deg, Found, SepCmaEs};
use cat_env::table::{fly_table, Ending, ServoTable};
use cat_env::{FlightSummary, Landing, LandingConfig, LandingReport, Release, RobotModel};
use rayon::prelude::*;

/// Settings of `optimize`.
#[derive(Debug, Clone, Copy)]
pub struct OptimizeConfig {
    pub tilt_deg: f64,
    /// Release evaluations in all.
    pub evals: usize,
    /// Row period, s.
    pub period_s: f64,
    pub seed: u64,
    pub max_step_s: f64,
    /// The release to search for (the model's 2 m drop by default).
    pub release: Release,
    /// Also stop every servo by touch-down (see the module doc).
    pub land: bool,
    /// The controller's latency, s: each row takes effect this late
    /// ([`ServoTable::delayed`]), so the table found is the commands to send.
    pub delay_s: f64,
}

impl OptimizeConfig {
    /// `table` sent on `model` from this release, to touch-down: the servos
    /// receive each row `delay_s` late.
    fn fly(
        &self,
        model: &RobotModel,
        table: &ServoTable,
    ) -> Result<(FlightSummary, cat_env::Flight), cat_env::FlightError> {
        let received = table.delayed(self.delay_s);
        fly_table(
            model,
            &self.release,
            &received,
            Ending::DROP,
            self.max_step_s,
        )
    }
}

/// With `land`: the cost of each rad/s a joint still turns at touch-down, J.
pub const LAND_PENALTY_J_PER_RAD_S: f64 = 0.5;
/// With `land`: joints slower than this at touch-down count as stopped, rad/s.
const STOPPED_RAD_S: f64 = 1e-3;
/// How long [`land_in_rapier`] simulates after touch-down, s (the landing
/// issue's success: on its feet and at rest 1.0 s after touch-down).
pub const LAND_DURATION_S: f64 = 1.0;

/// One flight of a table, scored.
struct Scored {
    /// E plus the penalties, J.
    cost: f64,
    /// Whether it meets every bound.
    feasible: bool,
    summary: FlightSummary,
}

/// Fly `table` and score it.
fn flight_cost(model: &RobotModel, table: &ServoTable, cfg: &OptimizeConfig) -> Scored {
    let (s, flight) = cfg
        .fly(model, table)
        .expect("a checked model and table fly");
    let mut c = cost(&s, cfg.tilt_deg);
    let mut feasible = violation_deg(&s, cfg.tilt_deg) == 0.0;
    if cfg.land {
        let moving: f64 = flight.joint_rates().iter().map(|r| r.abs()).sum();
        c += LAND_PENALTY_J_PER_RAD_S * moving;
        feasible &= moving <= STOPPED_RAD_S;
    }
    Scored {
        cost: c,
        feasible,
        summary: s,
    }
}

/// Land `table`'s flight in rapier3d: [`LAND_DURATION_S`] after touch-down,
/// the servos holding, at the landing's default stall torque unless
/// `stall_torque_nm` is given (at the servo shaft, N m).
pub fn land_in_rapier(
    model: &RobotModel,
    table: &ServoTable,
    cfg: &OptimizeConfig,
    stall_torque_nm: Option<f64>,
) -> anyhow::Result<LandingReport> {
    let (_, flight) = cfg.fly(model, table)?;
    let mut lc = LandingConfig {
        duration_s: LAND_DURATION_S,
        ..LandingConfig::default()
    };
    if let Some(t) = stall_torque_nm {
        lc.stall_torque_nm = t;
    }
    Ok(Landing::start(&flight, lc)?.finish()?)
}

/// Knots per servo of the restarts, in turn.
pub const KNOTS: [usize; 3] = [5, 6, 7];
/// Initial step of a restart, in units of the rate limits.
const RESTART_SIGMA: f64 = 0.3;
/// A restart has stalled after this many generations without its best cost
/// improving by 1e-4 J.
const STALL_GENERATIONS: usize = 150;
/// A restart may be cut short from this many evaluations on...
pub const RACE_AFTER_EVALS: usize = 6000;
/// ...when its best cost is this many times the best feasible E so far.
pub const RACE_FACTOR: f64 = 1.3;
/// The share of the evaluations the restarts get; the polish has the rest.
const RESTART_SHARE: f64 = 0.75;
/// The polish's initial step, rad/s (a tenth of the twist servos' limit).
const POLISH_SIGMA_RAD_S: f64 = 0.2;

/// Average of a table's commands over [t0, t1).
fn mean_command(table: &ServoTable, t0: f64, t1: f64) -> [f64; 5] {
    let mut acc = [0.0; 5];
    let mut cuts = vec![t0];
    cuts.extend(table.times_s.iter().copied().filter(|&t| t > t0 && t < t1));
    cuts.push(t1);
    for w in cuts.windows(2) {
        let c = table.command_at(w[0]);
        for j in 0..5 {
            acc[j] += c[j] * (w[1] - w[0]);
        }
    }
    acc.map(|a| a / (t1 - t0))
}

/// A table with a row every `period_s` from 0 to `horizon_s`, from flat numbers.
pub fn periodic_table(x: &[f64], period_s: f64, limits: &[f64; 5]) -> ServoTable {
    let rows = x.len() / 5;
    let times = (0..rows).map(|k| k as f64 * period_s).collect();
    let rates = (0..rows)
        .map(|k| std::array::from_fn(|j| x[5 * k + j].clamp(-limits[j], limits[j])))
        .collect();
    ServoTable::new(times, rates).expect("periodic times increase")
}

/// A table with a row every `period_s` up to `horizon_s` and one more, from
/// `knots` knots per servo: servo j's rate, in units of its rate limit, is
/// the piecewise-linear curve through `x[k * 5 + j]` (k = 0..knots, evenly
/// spread over [0, horizon_s], clamped to [−1, 1]), taken at each row's middle.
pub fn knot_table(
    x: &[f64],
    knots: usize,
    horizon_s: f64,
    period_s: f64,
    limits: &[f64; 5],
) -> ServoTable {
    assert!(
        knots >= 2 && x.len() == 5 * knots,
        "{} numbers for {knots} knots",
        x.len()
    );
    let rows = (horizon_s / period_s).ceil() as usize + 1;
    let at = |t: f64, j: usize| {
        let u = (t / horizon_s).clamp(0.0, 1.0) * (knots - 1) as f64;
        let k = (u.floor() as usize).min(knots - 2);
        let f = u - k as f64;
        let v = (1.0 - f) * x[k * 5 + j] + f * x[(k + 1) * 5 + j];
        v.clamp(-1.0, 1.0) * limits[j]
    };
    let times = (0..rows).map(|k| k as f64 * period_s).collect();
    let rates = (0..rows)
        .map(|k| std::array::from_fn(|j| at((k as f64 + 0.5) * period_s, j)))
        .collect();
    ServoTable::new(times, rates).expect("periodic times increase")
}

/// The best table of a search, with its score and convergence.
fn found(
    table: ServoTable,
    scored: Scored,
    evaluations: usize,
    convergence: Vec<(usize, f64)>,
) -> Found<()> {
    Found {
        schedule: (),
        feasible: scored.feasible,
        table,
        summary: scored.summary,
        evaluations,
        convergence,
    }
}

fn progress_bar(evals: usize) -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new(evals as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{bar:40} {pos}/{len} evals  {per_sec}  {eta}  best cost {msg} J",
        )
        .expect("valid template"),
    );
    bar
}

/// Where a search records its progress.
struct Progress<'a> {
    /// Evaluations before this phase.
    done: usize,
    convergence: &'a mut Vec<(usize, f64)>,
    bar: &'a indicatif::ProgressBar,
}

/// sep-CMA-ES on every row of a table (a row every `cfg.period_s`), started
/// from `start` with step `sigma` (rad/s), for `evals` evaluations.
fn polish(
    model: &RobotModel,
    start: &ServoTable,
    cfg: &OptimizeConfig,
    evals: usize,
    sigma: f64,
    progress: Progress,
) -> (ServoTable, usize) {
    let Progress {
        done,
        convergence,
        bar,
    } = progress;
    let t_land = cfg
        .fly(model, start)
        .expect("a checked model and table fly")
        .0
        .t_end_s;
    // Rows up to touch-down, and one more so a later landing still has commands.
    let rows = ((t_land / cfg.period_s).ceil() as usize + 1).max(2);
    let limits = model.servos.rate_limit_rad_s;
    let x0: Vec<f64> = (0..rows)
        .flat_map(|k| {
            let t0 = k as f64 * cfg.period_s;
            mean_command(start, t0, t0 + cfg.period_s)
        })
        .collect();
    let eval = |x: &[f64]| flight_cost(model, &periodic_table(x, cfg.period_s, &limits), cfg).cost;
    let before = convergence.last().map_or(f64::INFINITY, |p| p.1);
    let (_, x, used) = minimise(x0, sigma, evals, cfg.seed, eval, |n, c| {
        convergence.push((done + n, c.min(before)));
        bar.set_position((done + n) as u64);
        bar.set_message(format!("{:.4}", c.min(before)));
    });
    (periodic_table(&x, cfg.period_s, &limits), used)
}

/// CMA-ES on the table itself, minimising E subject to success, started from
/// `start` (the polish alone).
pub fn optimize_table(
    model: &RobotModel,
    start: &ServoTable,
    cfg: &OptimizeConfig,
) -> anyhow::Result<Found<()>> {
    anyhow::ensure!(cfg.period_s > 0.0, "--period must be > 0");
    let bar = progress_bar(cfg.evals);
    let mut convergence = Vec::new();
    let progress = Progress {
        done: 0,
        convergence: &mut convergence,
        bar: &bar,
    };
    let (table, used) = polish(model, start, cfg, cfg.evals, 0.5, progress);
    bar.finish_and_clear();
    let scored = flight_cost(model, &table, cfg);
    Ok(found(table, scored, used, convergence))
}

/// The time the release takes to touch down with the servos still, s: the
/// horizon the knots spread over.
fn still_touchdown_s(model: &RobotModel, cfg: &OptimizeConfig) -> f64 {
    let still = ServoTable::new(vec![0.0], vec![[0.0; 5]]).expect("one row");
    drop_summary(model, &still, cfg.max_step_s, &cfg.release).t_end_s
}

/// The cheapest successful table from nothing: restarts on smooth tables,
/// then the polish (see the module doc).
pub fn optimize_from_nothing(
    model: &RobotModel,
    cfg: &OptimizeConfig,
) -> anyhow::Result<Found<()>> {
    anyhow::ensure!(cfg.period_s > 0.0, "--period must be > 0");
    let limits = model.servos.rate_limit_rad_s;
    let horizon = still_touchdown_s(model, cfg) + cfg.period_s;
    let restart_evals = (cfg.evals as f64 * RESTART_SHARE) as usize;
    let bar = progress_bar(cfg.evals);
    let mut convergence: Vec<(usize, f64)> = Vec::new();
    // Best (feasible E, table) and, while none is feasible, the least cost.
    let mut best: Option<(f64, ServoTable)> = None;
    let mut fallback: Option<(f64, ServoTable)> = None;
    let mut used = 0;
    let mut restart = 0u64;
    while used < restart_evals {
        let knots = KNOTS[restart as usize % KNOTS.len()];
        let flight = |x: &[f64]| {
            flight_cost(
                model,
                &knot_table(x, knots, horizon, cfg.period_s, &limits),
                cfg,
            )
        };
        let seed = cfg.seed.wrapping_mul(1_000_003).wrapping_add(restart);
        let mut es = SepCmaEs::new(vec![0.0; 5 * knots], RESTART_SIGMA, seed);
        let (mut run_best, mut stall, mut run_used) = (f64::INFINITY, 0, 0);
        while used < restart_evals {
            let cands = es.ask();
            let flights: Vec<_> = cands.par_iter().map(|x| flight(x)).collect();
            used += cands.len();
            run_used += cands.len();
            let costs: Vec<f64> = flights.iter().map(|f| f.cost).collect();
            for (x, f) in cands.iter().zip(&flights) {
                let (c, e) = (f.cost, f.summary.energy.total_j());
                if f.feasible && best.as_ref().is_none_or(|b| e < b.0) {
                    best = Some((e, knot_table(x, knots, horizon, cfg.period_s, &limits)));
                }
                if fallback.as_ref().is_none_or(|b| c < b.0) {
                    fallback = Some((c, knot_table(x, knots, horizon, cfg.period_s, &limits)));
                }
            }
            let generation_best = costs.iter().copied().fold(f64::INFINITY, f64::min);
            if generation_best < run_best - 1e-4 {
                run_best = generation_best;
                stall = 0;
            } else {
                stall += 1;
            }
            let so_far = best.as_ref().map_or(f64::INFINITY, |b| b.0);
            let last = convergence.last().map_or(f64::INFINITY, |p| p.1);
            convergence.push((used, so_far.min(last)));
            bar.set_position(used as u64);
            bar.set_message(format!("{so_far:.4}"));
            es.tell(&cands, &costs);
            let hopeless = run_used >= RACE_AFTER_EVALS && run_best > RACE_FACTOR * so_far;
            if es.sigma < 1e-4 || stall > STALL_GENERATIONS || hopeless {
                break;
            }
        }
        restart += 1;
    }
    let start = best.or(fallback).expect("at least one generation ran").1;
    let (table, polished) = polish(
        model,
        &start,
        cfg,
        cfg.evals - used.min(cfg.evals),
        POLISH_SIGMA_RAD_S,
        Progress {
            done: used,
            convergence: &mut convergence,
            bar: &bar,
        },
    );
    bar.finish_and_clear();
    // The polish reports the best it saw; keep the restarts' table if that
    // one is better (the polish may find nothing better).
    let (p, s) = (
        flight_cost(model, &table, cfg),
        flight_cost(model, &start, cfg),
    );
    let polish_is_better = match (p.feasible, s.feasible) {
        (true, false) => true,
        (false, true) => false,
        _ => p.cost <= s.cost,
    };
    let evaluations = used + polished;
    Ok(match polish_is_better {
        true => found(table, p, evaluations, convergence),
        false => found(start, s, evaluations, convergence),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The oracle's latency: a closed-loop policy's commands, flown open loop
    /// a release's latency late, are that policy's own flight; on time they
    /// are not.
    #[test]
    fn commands_flown_a_latency_late_are_the_policys_flight() {
        let policy = crate::learned::tests::tiny_policy();
        let cfg = cat_env::EnvConfig {
            randomization: cat_env::Randomization::ROBUST,
            control_hz: policy.meta.control_hz,
            max_time_s: policy.meta.max_time_s,
            ..cat_env::EnvConfig::default()
        };
        let mut late_seeds = 0;
        for seed in 0..6 {
            let mut env = cat_env::CatEnv::new(cfg).unwrap();
            let (_, info) = env.reset(Some(seed)).unwrap();
            let delay_s = env.sensor_errors().latency_periods / cfg.control_hz;
            let (table, own) = crate::export::commands_table(&policy, &cfg, seed).unwrap();
            let fly = |delay_s: f64| {
                let o = OptimizeConfig {
                    tilt_deg: 10.0,
                    evals: 0,
                    period_s: 0.02,
                    seed: 0,
                    max_step_s: cfg.max_step_s,
                    release: info.release,
                    land: false,
                    delay_s,
                };
                flight_cost(&info.model, &table, &o).summary
            };
            let late = fly(delay_s);
            assert!(
                (late.t_end_s - own.t_end_s).abs() < 1e-9
                    && (late.tilt_front_deg - own.tilt_front_deg).abs() < 1e-5
                    && (late.tilt_back_deg - own.tilt_back_deg).abs() < 1e-5
                    && (late.energy.total_j() - own.energy.total_j()).abs() < 1e-7,
                "seed {seed}, {delay_s} s late: {late:?} against {own:?}"
            );
            if delay_s > 1e-3 {
                late_seeds += 1;
                let on_time = fly(0.0);
                assert!(
                    (on_time.energy.total_j() - own.energy.total_j()).abs() > 1e-4,
                    "seed {seed}: on time {on_time:?}, {own:?}"
                );
            }
        }
        assert!(late_seeds >= 3, "{late_seeds} of 6 releases have a latency");
    }

    #[test]
    fn mean_command_averages_over_the_window() {
        let t = ServoTable::new(vec![0.0, 0.01], vec![[1.0; 5], [3.0; 5]]).unwrap();
        assert!((mean_command(&t, 0.0, 0.02)[0] - 2.0).abs() < 1e-12);
    }

    #[test]
    fn a_seed_gives_the_same_table_on_any_number_of_threads() {
        let model = RobotModel::paper();
        let cfg = OptimizeConfig {
            tilt_deg: 1.0,
            evals: 1500,
            period_s: 0.02,
            seed: 3,
            max_step_s: cat_env::flight::DEFAULT_MAX_STEP_S,
            release: Release::paper(),
            land: false,
            delay_s: 0.0,
        };
        let on = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| optimize_from_nothing(&model, &cfg).unwrap())
        };
        let (a, b) = (on(1), on(2));
        assert_eq!(a.table, b.table);
        assert_eq!(a.convergence, b.convergence);
        assert!(a.evaluations <= cfg.evals + 50 && a.evaluations >= cfg.evals - 50);
        // The best cost never rises.
        assert!(a.convergence.windows(2).all(|w| w[1].1 <= w[0].1));
    }

    #[test]
    fn land_counts_the_servos_still_turning_at_touch_down() {
        let model = RobotModel::paper();
        let mut cfg = OptimizeConfig {
            tilt_deg: 180.0,
            evals: 1,
            period_s: 0.02,
            seed: 0,
            max_step_s: cat_env::flight::DEFAULT_MAX_STEP_S,
            release: Release::paper(),
            land: false,
            delay_s: 0.0,
        };
        // The front twist still turning at touch-down, at 2 rad/s.
        let moving = ServoTable::new(vec![0.0], vec![[0.0, 0.0, 2.0, 0.0, 0.0]]).unwrap();
        let a = flight_cost(&model, &moving, &cfg);
        let (c0, f0, e0) = (a.cost, a.feasible, a.summary.energy.total_j());
        cfg.land = true;
        let b = flight_cost(&model, &moving, &cfg);
        let (c1, f1, e1) = (b.cost, b.feasible, b.summary.energy.total_j());
        assert_eq!(e0, e1);
        assert!(c1 > c0 + LAND_PENALTY_J_PER_RAD_S * 1.0, "{c0} {c1}");
        assert!(f0 || !f1);
        assert!(!f1, "a turning servo is not stopped");
    }

    #[test]
    fn knot_tables_interpolate_between_knots_in_units_of_the_limits() {
        let limits = [2.0, 2.0, 10.0, 5.0, 10.0];
        // Two knots, 0 at t = 0 and 1 at the horizon: a ramp to the limit.
        let mut x = vec![0.0; 10];
        x[5..].copy_from_slice(&[1.0, 1.0, 1.0, 1.0, 3.0]);
        let t = knot_table(&x, 2, 0.1, 0.02, &limits);
        assert_eq!(t.times_s.len(), 6);
        // Row 2 covers [0.04, 0.06): its middle is half-way up the ramp.
        assert!((t.rates[2][2] - 5.0).abs() < 1e-12, "{:?}", t.rates[2]);
        // Past the horizon the last knot holds; 3 is clamped to the limit.
        assert!((t.rates[5][4] - 10.0).abs() < 1e-12);
    }
}

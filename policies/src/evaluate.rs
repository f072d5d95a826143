//! Evaluation rollouts: any policy, one release or many.
//!
//! [`run_episode`] is the one way an episode is run. Open-loop tables are
//! flown exactly by [`CatEnv::run_table`] (a step boundary at every row);
//! closed-loop policies act at the environment's control rate through
//! [`CatEnv::step`]. Either way the release (and, for the `robust` preset, the
//! randomised robot) comes from [`CatEnv::reset`] with the episode's seed, so
//! every policy sees the same releases, and the rapier landing (when the
//! config has one) is the environment's.

use crate::learned::LearnedPolicy;
use cat_env::landing::{LandingReport, LandingSample};
use cat_env::vec_env::derive_seed;
use cat_env::{
    CatEnv, EnvConfig, EpisodeOutcome, FlightSummary, ResetInfo, RobotModel, ServoTable,
    TracePoint, ACT_DIM, OBS_DIM,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution as _, StandardNormal};
use rayon::prelude::*;

/// A policy: what the servos are told, given what the robot senses.
pub trait Policy: Send + Sync {
    /// Servo rates, rad/s at the servo side (order 2, 3, 5, 7, 9), for the control
    /// step starting at time `t_s` with observation `obs` on robot `model`.
    fn servo_rates(&self, t_s: f64, obs: &[f32; OBS_DIM], model: &RobotModel) -> [f64; ACT_DIM];
    /// The open-loop table, if the policy is one: the environment then flies
    /// its switches exactly instead of at the control rate.
    fn as_table(&self) -> Option<&ServoTable> {
        None
    }
    /// A sampled command for stochastic evaluation (default: the deterministic one).
    fn sample(
        &self,
        t_s: f64,
        obs: &[f32; OBS_DIM],
        model: &RobotModel,
        _rng: &mut ChaCha8Rng,
    ) -> [f64; ACT_DIM] {
        self.servo_rates(t_s, obs, model)
    }
}

impl Policy for ServoTable {
    fn servo_rates(&self, t_s: f64, _obs: &[f32; OBS_DIM], _model: &RobotModel) -> [f64; ACT_DIM] {
        self.command_at(t_s)
    }
    fn as_table(&self) -> Option<&ServoTable> {
        Some(self)
    }
}

impl Policy for LearnedPolicy {
    /// The mean action (deterministic), clipped to [−1, 1] and scaled to the rate limits.
    fn servo_rates(&self, _t_s: f64, obs: &[f32; OBS_DIM], model: &RobotModel) -> [f64; ACT_DIM] {
        let a = self.action_mean(obs);
        std::array::from_fn(|j| (a[j] as f64).clamp(-1.0, 1.0) * model.servos.rate_limit_rad_s[j])
    }
    /// The Gaussian policy's sample, clipped and scaled like the mean.
    fn sample(
        &self,
        _t_s: f64,
        obs: &[f32; OBS_DIM],
        model: &RobotModel,
        rng: &mut ChaCha8Rng,
    ) -> [f64; ACT_DIM] {
        let a = self.action_mean(obs);
        std::array::from_fn(|j| {
            let e: f64 = StandardNormal.sample(rng);
            let v = a[j] as f64 + (self.log_std[j] as f64).exp() * e;
            v.clamp(-1.0, 1.0) * model.servos.rate_limit_rad_s[j]
        })
    }
}

/// Whether a learned policy acts on its mean or on samples of its Gaussian.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum Actions {
    /// The mean action: deterministic.
    #[default]
    Mean,
    /// Sampled actions, seeded from the episode's seed.
    Sampled,
}

/// How an episode is run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RunOptions {
    /// Record the joints and commands over the flight (for plots and exports).
    pub trace: bool,
    pub actions: Actions,
}

impl RunOptions {
    /// With a trace.
    pub const TRACED: RunOptions = RunOptions {
        trace: true,
        actions: Actions::Mean,
    };
}

/// One evaluated release.
#[derive(Debug, Clone)]
pub struct Episode {
    /// The release and robot it started from.
    pub start: ResetInfo,
    /// The flight, to touch-down.
    pub summary: FlightSummary,
    /// The episode's outcome as the environment reports it (its return, and
    /// the rapier landing's report when the config has a landing).
    pub outcome: EpisodeOutcome,
    /// The flight's trace, with [`RunOptions::trace`].
    pub trace: Vec<TracePoint>,
    /// The landing's samples, when the landing config records them.
    pub landing_trace: Vec<LandingSample>,
    /// The flight as it ended: at touch-down, or where the episode was cut
    /// (its whole state, to hand over to another engine).
    pub flight: cat_env::Flight,
}

impl Episode {
    /// The rapier landing's report, when the config has a landing and the
    /// flight touched down.
    pub fn landing(&self) -> Option<&LandingReport> {
        self.outcome.landing.as_ref()
    }
}

/// Run one release of `policy` in an environment of `cfg`, reset with `seed`.
/// This is the one way an episode is run: an open-loop table is flown by
/// [`CatEnv::run_table`] (a step boundary at every row), any other policy acts
/// at the control rate through [`CatEnv::step`].
pub fn run_episode(
    policy: &dyn Policy,
    cfg: &EnvConfig,
    seed: u64,
    opts: RunOptions,
) -> anyhow::Result<Episode> {
    let mut env = CatEnv::new(*cfg)?;
    let (mut obs, start) = env.reset(Some(seed))?;
    let mut trace = Vec::new();
    let outcome = match policy.as_table() {
        Some(table) => env.run_table(table, opts.trace.then_some(&mut trace))?,
        None => {
            let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5eed_a5a5);
            loop {
                let t = env.flight().time_s();
                let rates = match opts.actions {
                    Actions::Sampled => policy.sample(t, &obs, &start.model, &mut rng),
                    Actions::Mean => policy.servo_rates(t, &obs, &start.model),
                };
                if opts.trace && env.landing().is_none() {
                    trace.push(TracePoint::of(env.flight(), rates));
                }
                let action: [f32; ACT_DIM] = std::array::from_fn(|j| rates[j] as f32);
                let s = env.step(&action)?;
                obs = s.obs;
                if let Some(outcome) = s.info.outcome {
                    if opts.trace {
                        trace.push(TracePoint::of(env.flight(), [0.0; 5]));
                    }
                    break outcome;
                }
            }
        }
    };
    Ok(Episode {
        start,
        summary: env.flight().summary(),
        outcome,
        trace,
        landing_trace: env
            .landing()
            .map(|l| l.trace().to_vec())
            .unwrap_or_default(),
        flight: env.flight().clone(),
    })
}

/// `n` releases of `policy` in parallel, the i-th reset with `derive_seed(seed, i)`.
pub fn evaluate_many(
    policy: &dyn Policy,
    cfg: &EnvConfig,
    n: usize,
    seed: u64,
    opts: RunOptions,
) -> anyhow::Result<Vec<Episode>> {
    let mut all = Vec::with_capacity(n);
    evaluate_in_chunks(policy, cfg, n, seed, opts, |_, chunk| {
        all.extend(chunk);
        Ok(())
    })?;
    Ok(all)
}

/// How many releases [`evaluate_in_chunks`] runs at a time.
pub const CHUNK: usize = 4096;

/// The releases of [`evaluate_many`], handed to `each` a chunk at a time, in
/// order, with the index of the chunk's first release: many releases need
/// never hold an [`Episode`] each.
pub fn evaluate_in_chunks(
    policy: &dyn Policy,
    cfg: &EnvConfig,
    n: usize,
    seed: u64,
    opts: RunOptions,
    mut each: impl FnMut(usize, Vec<Episode>) -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    for first in (0..n).step_by(CHUNK) {
        let chunk = (first..(first + CHUNK).min(n))
            .into_par_iter()
            .map(|i| run_episode(policy, cfg, derive_seed(seed, i as u64), opts))
            .collect::<anyhow::Result<Vec<_>>>()?;
        each(first, chunk)?;
    }
    Ok(())
}

/// One CSV row per episode: the release (roll away from upside down and
/// pitch, degrees, as z-y-x Euler angles of S's attitude; spin, rad/s, world
/// frame; masses, kg), then the outcome.
pub fn episodes_csv(episodes: &[Episode]) -> String {
    EPISODES_CSV_HEADER.to_string() + &episodes_csv_rows(0, episodes)
}

/// The columns a rapier landing adds to each row of [`episodes_csv_rows`].
pub const LANDING_CSV_COLUMNS: &str =
    ",on_feet,at_rest,rest_tilt_front_deg,rest_tilt_back_deg,peak_force_n,energy_after_touchdown_j,diverged";

/// The header line of [`episodes_csv`].
pub const EPISODES_CSV_HEADER: &str = "episode,drop_height_m,roll_deg,pitch_deg,spin_x_rad_s,spin_y_rad_s,spin_z_rad_s,torso_kg,legs_kg,\
     flip_deg,tilt_front_deg,tilt_back_deg,landing_ready,success,energy_j,w1_j,w2_j,w7_j,t_end_s,first_contact\n";

/// The rows of [`episodes_csv`] for `episodes`, the first numbered `first`.
pub fn episodes_csv_rows(first: usize, episodes: &[Episode]) -> String {
    let mut out = String::new();
    for (k, e) in episodes.iter().enumerate() {
        let i = first + k;
        let (x, r, m) = (&e.summary, &e.start.release, &e.start.model);
        let (roll, pitch, _) = r.attitude.euler_angles();
        // Roll away from 180°, wrapped to (−180°, 180°].
        let roll = (roll.to_degrees() + 360.0) % 360.0 - 180.0;
        let w = r.spin_rad_s;
        out += &format!(
            "{i},{:.4},{:.4},{:.4},{:.5},{:.5},{:.5},{:.5},{:.5},",
            r.com_height_m,
            roll,
            pitch.to_degrees(),
            w.x,
            w.y,
            w.z,
            m.torso.mass_kg,
            m.legs.mass_kg
        );
        out += &format!(
            "{:.6},{:.6},{:.6},{},{},{:.6},{:.6},{:.6},{:.6},{:.6},{}\n",
            x.flip_deg,
            x.tilt_front_deg,
            x.tilt_back_deg,
            x.landing_ready,
            x.success(10.0),
            x.energy.total_j(),
            x.energy.w1_j(),
            x.energy.w2_j(),
            x.energy.w7_j(),
            x.t_end_s,
            x.touchdown.map(|t| t.body_name()).unwrap_or("none")
        );
        // With a landing, its columns ([`LANDING_CSV_COLUMNS`]) end the row.
        if let Some(l) = e.landing() {
            out.pop();
            out += &format!(
                ",{},{},{:.4},{:.4},{:.1},{:.5},{}\n",
                l.on_feet,
                l.at_rest,
                l.rest_tilt_front_deg,
                l.rest_tilt_back_deg,
                l.peak_force_n,
                l.energy_after_touchdown_j,
                l.diverged_at_s.is_some()
            );
        }
    }
    out
}

/// Distribution of one figure over episodes.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Distribution {
    pub mean: f64,
    pub p5: f64,
    pub p95: f64,
    /// The largest value (the worst, for tilts and energy).
    pub max: f64,
}

impl Distribution {
    pub fn of(values: &[f64]) -> Distribution {
        let mut v = values.to_vec();
        v.sort_by(f64::total_cmp);
        let q = |p: f64| v[((p * (v.len() - 1) as f64).round() as usize).min(v.len() - 1)];
        Distribution {
            mean: v.iter().sum::<f64>() / v.len() as f64,
            p5: q(0.05),
            p95: q(0.95),
            max: *v.last().expect("at least one episode"),
        }
    }
}

/// How many landings ended each way that is not on the feet.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub struct LandingFailures {
    /// Still moving when the landing's time ran out.
    pub still_moving: usize,
    /// At rest, the worse half tilted at least [`LandingStats::ON_BACK_DEG`].
    pub on_its_back: usize,
    /// At rest, neither on its feet nor on its back.
    pub on_its_side: usize,
    /// The flight never touched down (truncated in the air).
    pub no_touchdown: usize,
    /// rapier blew up ([`LandingReport::diverged_at_s`]); more substeps or a
    /// softer contact avoid it.
    pub diverged: usize,
}

/// The rapier landings of many releases (`policies eval --episodes N --landing rapier`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct LandingStats {
    /// Fraction resting on its feet at the landing's end.
    pub on_feet_rate: f64,
    /// Fraction at rest at the end.
    pub at_rest_rate: f64,
    pub rest_tilt_front_deg: Distribution,
    pub rest_tilt_back_deg: Distribution,
    /// Peak ground force (averaged over the landing's force window), N.
    pub peak_force_n: Distribution,
    /// Servo work after touch-down, J.
    pub energy_after_touchdown_j: Distribution,
    pub failures: LandingFailures,
}

impl LandingStats {
    /// A worse half at least this far from upright, at rest, is on its back, degrees.
    pub const ON_BACK_DEG: f64 = 120.0;

    /// The statistics of `landings`, one per release (None: it never touched
    /// down). None of them at all gives None.
    pub fn of(landings: &[Option<LandingReport>]) -> Option<LandingStats> {
        let done: Vec<&LandingReport> = landings.iter().flatten().collect();
        if done.is_empty() {
            return None;
        }
        let n = landings.len() as f64;
        // A blown-up landing's state means nothing: the distributions leave it out.
        let sane: Vec<&LandingReport> = done
            .iter()
            .copied()
            .filter(|l| l.diverged_at_s.is_none())
            .collect();
        let pool = if sane.is_empty() { &done } else { &sane };
        let d = |f: &dyn Fn(&LandingReport) -> f64| {
            Distribution::of(&pool.iter().map(|l| f(l)).collect::<Vec<_>>())
        };
        let mut failures = LandingFailures {
            no_touchdown: landings.len() - done.len(),
            ..LandingFailures::default()
        };
        for l in done.iter().filter(|l| !l.on_feet) {
            if l.diverged_at_s.is_some() {
                failures.diverged += 1;
                continue;
            }
            let worse = l.rest_tilt_front_deg.max(l.rest_tilt_back_deg);
            match (l.at_rest, worse >= Self::ON_BACK_DEG) {
                (false, _) => failures.still_moving += 1,
                (true, true) => failures.on_its_back += 1,
                (true, false) => failures.on_its_side += 1,
            }
        }
        Some(LandingStats {
            on_feet_rate: done.iter().filter(|l| l.on_feet).count() as f64 / n,
            at_rest_rate: done.iter().filter(|l| l.at_rest).count() as f64 / n,
            rest_tilt_front_deg: d(&|l| l.rest_tilt_front_deg),
            rest_tilt_back_deg: d(&|l| l.rest_tilt_back_deg),
            peak_force_n: d(&|l| l.peak_force_n),
            energy_after_touchdown_j: d(&|l| l.energy_after_touchdown_j),
            failures,
        })
    }
}

/// Summary statistics of many episodes.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct EvalStats {
    pub episodes: usize,
    /// Fraction that are docs/model.md flight successes at the 10° bound
    /// (turned over and upright at touch-down). Whether it then stands is
    /// the landing's [`LandingStats::on_feet_rate`].
    pub flight_success_rate: f64,
    /// Fraction landing-ready at touch-down.
    pub landing_ready_rate: f64,
    pub flip_deg: Distribution,
    pub tilt_front_deg: Distribution,
    pub tilt_back_deg: Distribution,
    pub energy_j: Distribution,
    pub w1_j: Distribution,
    pub w2_j: Distribution,
    pub w7_j: Distribution,
    pub touchdown_s: Distribution,
}

impl EvalStats {
    pub fn of(episodes: &[Episode]) -> EvalStats {
        let s: Vec<FlightSummary> = episodes.iter().map(|e| e.summary).collect();
        Self::of_flights(&s)
    }

    /// The statistics of the flights of many episodes.
    pub fn of_flights(s: &[FlightSummary]) -> EvalStats {
        let d = |f: &dyn Fn(&FlightSummary) -> f64| {
            Distribution::of(&s.iter().map(f).collect::<Vec<_>>())
        };
        let n = s.len() as f64;
        EvalStats {
            episodes: s.len(),
            flight_success_rate: s.iter().filter(|x| x.success(10.0)).count() as f64 / n,
            landing_ready_rate: s.iter().filter(|x| x.landing_ready).count() as f64 / n,
            flip_deg: d(&|x| x.flip_deg),
            tilt_front_deg: d(&|x| x.tilt_front_deg),
            tilt_back_deg: d(&|x| x.tilt_back_deg),
            energy_j: d(&|x| x.energy.total_j()),
            w1_j: d(&|x| x.energy.w1_j()),
            w2_j: d(&|x| x.energy.w2_j()),
            w7_j: d(&|x| x.energy.w7_j()),
            touchdown_s: d(&|x| x.t_end_s),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::PaperSchedule;
    use cat_env::{ActionMode, Preset};

    #[test]
    fn table_episode_on_the_paper_preset_is_the_exact_flight() {
        let table = PaperSchedule::baseline().to_table().unwrap();
        let cfg = EnvConfig::for_preset(Preset::Paper, RobotModel::paper(), ActionMode::ServoRates);
        let e = run_episode(&table, &cfg, 0, RunOptions::default()).unwrap();
        let (exact, _) = cat_env::table::fly_table(
            &RobotModel::paper(),
            &cat_env::Release::paper(),
            &table,
            cat_env::table::Ending::TouchDown { max_time_s: 1.5 },
            cfg.max_step_s,
        )
        .unwrap();
        assert_eq!(e.summary, exact);
        assert!(e.trace.is_empty());
        // A trace samples every 5 ms, and moves the figures only within the
        // solver's step error.
        let traced = run_episode(&table, &cfg, 0, RunOptions::TRACED).unwrap();
        assert!(traced.trace.len() > 100);
        assert!((traced.summary.flip_deg - exact.flip_deg).abs() < 1e-5);
        assert!((traced.summary.energy.total_j() - exact.energy.total_j()).abs() < 1e-5);
    }

    #[test]
    fn the_episode_csv_gives_each_release_it_flew() {
        use cat_env::nalgebra::{UnitQuaternion, Vector3};
        let table = PaperSchedule::baseline().to_table().unwrap();
        let cfg =
            EnvConfig::for_preset(Preset::Robust, RobotModel::paper(), ActionMode::ServoRates);
        let episodes = evaluate_many(&table, &cfg, 20, 5, RunOptions::default()).unwrap();
        let csv = episodes_csv(&episodes);
        let mut lines = csv.lines();
        let header: Vec<&str> = lines.next().unwrap().split(',').collect();
        let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
        for (line, e) in lines.zip(&episodes) {
            let v: Vec<&str> = line.split(',').collect();
            assert_eq!(v.len(), header.len());
            let num = |name: &str| v[col(name)].parse::<f64>().unwrap();
            let r = &e.start.release;
            assert!((num("drop_height_m") - r.com_height_m).abs() < 1e-4);
            let (roll, pitch) = (num("roll_deg"), num("pitch_deg"));
            assert!(roll.abs() <= 45.0 && pitch.abs() <= 20.0, "{roll} {pitch}");
            // The columns rebuild the release attitude: pitch after roll from upside down.
            let rebuilt = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), pitch.to_radians())
                * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), (180.0 + roll).to_radians());
            assert!(rebuilt.angle_to(&r.attitude) < 1e-5, "{line}");
            assert!((num("spin_y_rad_s") - r.spin_rad_s.y).abs() < 1e-5);
            assert!((num("legs_kg") - e.start.model.legs.mass_kg).abs() < 1e-5);
            assert!((num("tilt_front_deg") - e.summary.tilt_front_deg).abs() < 1e-5);
        }
        // The releases differ, as the preset's spread says they should.
        let heights: Vec<f64> = episodes
            .iter()
            .map(|e| e.start.release.com_height_m)
            .collect();
        assert!(heights.iter().any(|h| *h < 2.0) && heights.iter().any(|h| *h > 2.0));
    }

    #[test]
    fn distribution_percentiles() {
        let v: Vec<f64> = (0..=100).map(|x| x as f64).collect();
        let d = Distribution::of(&v);
        assert_eq!((d.p5, d.p95, d.max), (5.0, 95.0, 100.0));
        assert!((d.mean - 50.0).abs() < 1e-12);
    }
}

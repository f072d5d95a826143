//! `CatEnv`: one robot, one release at a time, with Gymnasium's API shape.
//!
//! * `reset(seed) -> (obs, info)`, `step(action) -> StepResult { obs, reward,
//!   terminated, truncated, info }`, and [`Space`]s with bounds, shapes and names.
//! * Action: the five servo rates (servos 2, 3, 5, 7, 9), rad/s at the servo
//!   side ([`ActionMode::ServoRates`]) or scaled to [−1, 1] of each servo's rate
//!   limit ([`ActionMode::Normalized`]). Out-of-bounds actions are clipped and
//!   reported in `info`; NaN or infinity is an error and leaves the state as it was.
//! * Episode: the model's 2 m drop (`docs/model.md`); terminated at touch-down, truncated at
//!   `max_time_s` if the robot never lands.
//! * Observation: see [`crate::spaces::OBS_NAMES`]; indices below
//!   [`crate::spaces::N_SENSOR_OBS`] are what the robot's own sensors give
//!   (encoders, gyroscope, attitude estimate, clock), the rest are privileged
//!   (known in simulation only).
//! * Release: drawn by [`crate::release::Randomization`] at each reset,
//!   with the sensor errors of [`crate::sensors`] and the control latency.
//!   A command takes effect `latency` into its control period; until then
//!   the previous one holds (in flight: the landing applies commands at
//!   once, and [`CatEnv::run_table`] flies a table without latency, which
//!   would only shift it as a whole).
//!
//! One step allocates nothing on the heap.

use crate::dynamics::{BACK, FORE_LEGS, FRONT, HIND_LEGS};
use crate::flight::{Energy, Flight, FlightConfig, FlightError, Release, DEFAULT_MAX_STEP_S};
use crate::landing::{Landing, LandingConfig, LandingError, LandingReport};
use crate::model::RobotModel;
use crate::release::{Preset, Randomization};
use crate::render::{cylinders, render, BodyPoses, Camera};
use crate::reward::{RewardConfig, TouchDownPose};
use crate::sensors::{release_inertia, ObservedState, SensorDraw, Sensors};
use crate::spaces::{observation_space, pack_observation, Space, ACT_DIM, ACT_NAMES, OBS_DIM};
use crate::table::{drive_table, ServoTable};
use nalgebra::Vector3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// How actions are read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ActionMode {
    /// Servo rates, rad/s at the servo side, within each servo's rate limit.
    ServoRates,
    /// [−1, 1], scaled to each servo's rate limit (for trainers).
    Normalized,
}

/// Everything that defines an environment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EnvConfig {
    pub model: RobotModel,
    /// Control rate, Hz. 50 Hz: a hobby servo's PWM rate.
    pub control_hz: f64,
    /// Truncate an episode that has not landed by this time, s.
    pub max_time_s: f64,
    pub action_mode: ActionMode,
    pub reward: RewardConfig,
    pub randomization: Randomization,
    /// Largest RK4 step of the flight, s.
    pub max_step_s: f64,
    /// Simulate the landing with rapier3d after touch-down (None: the episode
    /// ends at touch-down). Slower: about 28 ms of wall time per landing.
    /// With it, the episode goes on through the landing, the policy driving
    /// the servos when [`LandingConfig::servos`] is `Follow`.
    pub landing: Option<LandingConfig>,
}

impl Default for EnvConfig {
    fn default() -> Self {
        EnvConfig {
            model: RobotModel::paper(),
            control_hz: 50.0,
            max_time_s: 1.5,
            action_mode: ActionMode::ServoRates,
            reward: RewardConfig::default(),
            randomization: Randomization::PAPER,
            max_step_s: DEFAULT_MAX_STEP_S,
            landing: None,
        }
    }
}

impl EnvConfig {
    /// The config of a release preset, for robot `model`, reading actions as
    /// `action_mode`; every other field at its default.
    pub fn for_preset(preset: Preset, model: RobotModel, action_mode: ActionMode) -> Self {
        EnvConfig {
            model,
            randomization: preset.randomization(),
            action_mode,
            ..EnvConfig::default()
        }
    }
}

/// One point of an episode's trace, for plots and exports.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TracePoint {
    pub t_s: f64,
    /// q2, q3, q5, q7, q9, rad.
    pub joints_rad: [f64; 5],
    /// Servo commands in force from `t_s`, rad/s at the servo side.
    pub servo_rates: [f64; 5],
    /// Every body's pose, for pictures.
    pub poses: BodyPoses,
}

impl TracePoint {
    /// `flight` now, with the commands `servo_rates` in force from here.
    pub fn of(flight: &Flight, servo_rates: [f64; 5]) -> Self {
        TracePoint {
            t_s: flight.time_s(),
            joints_rad: flight.joint_angles(),
            servo_rates,
            poses: flight.body_poses(),
        }
    }
}

/// Why the environment refused something.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum EnvError {
    #[error("action[{index}] ({name}) is not finite: {value}")]
    NonFiniteAction {
        index: usize,
        name: &'static str,
        value: f32,
    },
    #[error("step() after the episode ended: call reset() first")]
    EpisodeOver,
    #[error("step() before the first reset(): call reset() first")]
    NotReset,
    #[error("invalid environment config: {0}")]
    Config(String),
    #[error(transparent)]
    Flight(#[from] FlightError),
    #[error(transparent)]
    Landing(#[from] LandingError),
    #[error(transparent)]
    Randomization(#[from] crate::release::RandomizationError),
}

/// The model's figures at the end of an episode.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EpisodeOutcome {
    pub flip_deg: f64,
    pub tilt_front_deg: f64,
    pub tilt_back_deg: f64,
    pub energy: Energy,
    /// Touch-down time, s (None: truncated in the air).
    pub touchdown_s: Option<f64>,
    /// Index into [`crate::dynamics::BODY_NAMES`] of the first body to touch.
    pub first_contact: Option<usize>,
    pub landing_ready: bool,
    /// The model's success: both tilts ≤ 10° ([`crate::reward::SUCCESS_TILT_DEG`])
    /// and landing-ready, whatever bound the reward's bonus uses.
    pub success: bool,
    /// Sum of the rewards of the episode.
    pub episode_return: f64,
    /// The rapier landing's outcome, when the config has one and it ran.
    pub landing: Option<LandingReport>,
    /// Control steps taken.
    pub length: u32,
}

/// What a step reports besides the observation and reward.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StepInfo {
    /// Which action elements were clipped to the action space.
    pub clipped: [bool; ACT_DIM],
    /// Set on the last step of an episode.
    pub outcome: Option<EpisodeOutcome>,
}

/// The result of one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepResult {
    pub obs: [f32; OBS_DIM],
    pub reward: f64,
    /// Touch-down.
    pub terminated: bool,
    /// Time limit reached in the air.
    pub truncated: bool,
    pub info: StepInfo,
}

/// What reset reports.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ResetInfo {
    /// The release this episode starts from.
    pub release: Release,
    /// The robot of this episode (masses and limits as randomised).
    pub model: RobotModel,
}

/// The environment.
#[derive(Debug, Clone)]
pub struct CatEnv {
    cfg: EnvConfig,
    flight: Flight,
    rng: ChaCha8Rng,
    dt: f64,
    energy_so_far: f64,
    episode_return: f64,
    steps: u32,
    done: bool,
    servo_limits: [f64; ACT_DIM],
    /// The rapier landing, from touch-down on (with `cfg.landing`).
    landing: Option<Landing>,
    /// The observation space's bounds, which [`CatEnv::observe`] clamps to.
    obs_low: [f32; OBS_DIM],
    obs_high: [f32; OBS_DIM],
    /// The robot's sensors in this episode.
    sensors: Sensors,
    /// The last observation, as the sensors gave it.
    obs: [f32; OBS_DIM],
    /// The servo commands in force, rad/s (the latency holds them into the next period).
    rates_in_force: [f64; ACT_DIM],
    /// Whether `reset` has started an episode yet.
    ever_reset: bool,
}

impl CatEnv {
    /// Why a step cannot be taken now that the env is done.
    fn over(&self) -> EnvError {
        match self.ever_reset {
            true => EnvError::EpisodeOver,
            false => EnvError::NotReset,
        }
    }

    /// A new environment; call [`CatEnv::reset`] before stepping.
    pub fn new(cfg: EnvConfig) -> Result<Self, EnvError> {
        cfg.model.validate().map_err(FlightError::from)?;
        if !(cfg.control_hz > 0.0 && cfg.control_hz.is_finite()) {
            return Err(EnvError::Config(format!(
                "control_hz must be > 0, got {}",
                cfg.control_hz
            )));
        }
        if !(cfg.max_time_s > 0.0 && cfg.max_time_s.is_finite()) {
            return Err(EnvError::Config(format!(
                "max_time_s must be > 0, got {}",
                cfg.max_time_s
            )));
        }
        cfg.reward.validate().map_err(EnvError::Config)?;
        cfg.randomization.check()?;
        cfg.randomization
            .check_model(&cfg.model)
            .map_err(FlightError::from)?;
        if let Some(l) = &cfg.landing {
            l.validate()?;
        }
        let flight = Flight::new(&cfg.model, &Release::paper(), flight_config(&cfg))?;
        let mut env = CatEnv {
            landing: None,
            dt: 1.0 / cfg.control_hz,
            servo_limits: cfg.model.servos.rate_limit_rad_s,
            cfg,
            flight,
            rng: ChaCha8Rng::seed_from_u64(0),
            energy_so_far: 0.0,
            episode_return: 0.0,
            steps: 0,
            done: true,
            ever_reset: false,
            obs_low: [0.0; OBS_DIM],
            obs_high: [0.0; OBS_DIM],
            sensors: Sensors::new(
                SensorDraw::EXACT,
                0.0,
                1.0 / cfg.control_hz,
                nalgebra::Matrix3::identity(),
            ),
            obs: [0.0; OBS_DIM],
            rates_in_force: [0.0; ACT_DIM],
        };
        env.set_bounds();
        Ok(env)
    }

    fn set_bounds(&mut self) {
        let space = self.observation_space();
        self.obs_low.copy_from_slice(&space.low);
        self.obs_high.copy_from_slice(&space.high);
    }

    pub fn config(&self) -> &EnvConfig {
        &self.cfg
    }

    /// The observation space: bounds in [`OBS_NAMES`](crate::OBS_NAMES)' order.
    pub fn observation_space(&self) -> Space {
        let t_max = self.cfg.max_time_s + self.cfg.landing.map_or(0.0, |l| l.duration_s);
        observation_space(
            &self.cfg.model,
            &self.cfg.randomization,
            self.cfg.landing.is_some(),
            t_max as f32 + self.dt as f32,
        )
    }

    /// The action space.
    pub fn action_space(&self) -> Space {
        let (low, high) = match self.cfg.action_mode {
            ActionMode::Normalized => (vec![-1.0; ACT_DIM], vec![1.0; ACT_DIM]),
            ActionMode::ServoRates => (
                self.cfg
                    .model
                    .servos
                    .rate_limit_rad_s
                    .iter()
                    .map(|v| -*v as f32)
                    .collect(),
                self.cfg
                    .model
                    .servos
                    .rate_limit_rad_s
                    .iter()
                    .map(|v| *v as f32)
                    .collect(),
            ),
        };
        Space {
            low,
            high,
            names: ACT_NAMES.to_vec(),
        }
    }

    /// Start an episode. With `Some(seed)` the episode's randomness restarts
    /// from that seed; with `None` it continues from the previous episode's.
    pub fn reset(&mut self, seed: Option<u64>) -> Result<([f32; OBS_DIM], ResetInfo), EnvError> {
        if let Some(s) = seed {
            self.rng = ChaCha8Rng::seed_from_u64(s);
        }
        let (model, release) = self
            .cfg
            .randomization
            .sample(&self.cfg.model, &mut self.rng);
        let sensors = self.cfg.randomization.sensors.draw(&mut self.rng);
        self.start(model, release, sensors)?;
        Ok((self.observe(), ResetInfo { release, model }))
    }

    /// Start an episode from a given robot and release instead of a sampled one
    /// (Gymnasium's `reset` with options), with exact sensors and no latency.
    /// The environment's random stream is left as it was.
    pub fn reset_to(
        &mut self,
        model: &RobotModel,
        release: &Release,
    ) -> Result<[f32; OBS_DIM], EnvError> {
        model.validate().map_err(FlightError::from)?;
        self.start(*model, *release, SensorDraw::EXACT)?;
        Ok(self.observe())
    }

    fn start(
        &mut self,
        model: RobotModel,
        release: Release,
        sensors: SensorDraw,
    ) -> Result<(), EnvError> {
        self.flight = Flight::new(&model, &release, flight_config(&self.cfg))?;
        self.servo_limits = model.servos.rate_limit_rad_s;
        self.energy_so_far = 0.0;
        self.episode_return = 0.0;
        self.steps = 0;
        self.done = false;
        self.ever_reset = true;
        self.landing = None;
        self.rates_in_force = [0.0; ACT_DIM];
        let inertia = release_inertia(&self.cfg.model, &release.shape_rad);
        self.sensors = Sensors::new(sensors, release.com_height_m, self.dt, inertia);
        self.obs = self.measure();
        Ok(())
    }

    /// Fly the episode that [`CatEnv::reset`] started with an open-loop
    /// `table`, exactly: the flight gets a step boundary at every row, since a
    /// table's switches fall between control steps (`docs/model.md`). It ends
    /// at touch-down or at `max_time_s`; with the rapier landing on, the table
    /// goes on giving its commands at the control rate until the landing ends.
    /// The reward is the one stepping would give, summed. With `trace`, the
    /// joints and commands are recorded every `TRACE_STEP_S` (those sample
    /// times become step boundaries too: the figures move within the solver's
    /// step error, about 1e-6°).
    pub fn run_table(
        &mut self,
        table: &ServoTable,
        mut trace: Option<&mut Vec<TracePoint>>,
    ) -> Result<EpisodeOutcome, EnvError> {
        if self.done {
            return Err(self.over());
        }
        let t_max = self.cfg.max_time_s;
        let record = |f: &Flight, trace: &mut Option<&mut Vec<TracePoint>>| {
            if let Some(tr) = trace.as_deref_mut() {
                tr.push(TracePoint::of(f, table.command_at(f.time_s())));
            }
        };
        match trace.is_some() {
            false => drive_table(&mut self.flight, table, t_max)?,
            true => {
                let mut t = 0.0;
                while self.flight.touchdown().is_none() && t < t_max {
                    record(&self.flight, &mut trace);
                    t += Self::TRACE_STEP_S;
                    drive_table(&mut self.flight, table, t.min(t_max))?;
                }
                record(&self.flight, &mut trace);
            }
        }
        let e = self.flight.energy().total_j();
        let mut reward = self.cfg.reward.energy_cost(e - self.energy_so_far);
        self.energy_so_far = e;
        self.steps = (self.flight.time_s() / self.dt).ceil() as u32;
        if let Some(td) = self.flight.touchdown() {
            reward += self.cfg.reward.terminal(&self.touchdown_pose());
            if let Some(cfg) = self.cfg.landing {
                self.landing = Some(Landing::start(&self.flight, cfg)?);
                while !self.landing.as_ref().is_some_and(Landing::is_over) {
                    let t = td.time_s + self.landing.as_ref().map_or(0.0, |l| l.robot().time_s());
                    let (r, _) = self.step_landing(&table.command_at(t))?;
                    reward += r;
                    self.steps += 1;
                }
            }
        }
        self.episode_return += reward;
        self.done = true;
        self.obs = self.measure();
        Ok(self.outcome())
    }

    /// The trace's sampling period in [`CatEnv::run_table`], s.
    pub const TRACE_STEP_S: f64 = 0.005;

    /// Take one control step.
    pub fn step(&mut self, action: &[f32; ACT_DIM]) -> Result<StepResult, EnvError> {
        if let Some(j) = action.iter().position(|a| !a.is_finite()) {
            return Err(EnvError::NonFiniteAction {
                index: j,
                name: ACT_NAMES[j],
                value: action[j],
            });
        }
        if self.done {
            return Err(self.over());
        }
        let mut clipped = [false; ACT_DIM];
        let mut rates = [0.0; ACT_DIM];
        for j in 0..ACT_DIM {
            let lim = self.servo_limits[j];
            let (a, bound) = match self.cfg.action_mode {
                ActionMode::Normalized => (action[j] as f64, 1.0),
                ActionMode::ServoRates => (action[j] as f64, lim),
            };
            clipped[j] = a.abs() > bound;
            let a = a.clamp(-bound, bound);
            rates[j] = match self.cfg.action_mode {
                ActionMode::Normalized => a * lim,
                ActionMode::ServoRates => a,
            };
        }
        let (reward, terminated, truncated) = if self.landing.is_some() {
            let (reward, over) = self.step_landing(&rates)?;
            (reward, over, false)
        } else {
            self.step_flight(&rates)?
        };
        self.steps += 1;
        self.episode_return += reward;
        self.obs = self.measure();
        let mut info = StepInfo {
            clipped,
            outcome: None,
        };
        if terminated || truncated {
            self.done = true;
            info.outcome = Some(self.outcome());
        }
        Ok(StepResult {
            obs: self.observe(),
            reward,
            terminated,
            truncated,
            info,
        })
    }

    /// A control step of the flight: (reward, terminated, truncated).
    fn step_flight(&mut self, rates: &[f64; ACT_DIM]) -> Result<(f64, bool, bool), EnvError> {
        let late_s = self.sensors.draw().latency_periods * self.dt;
        let mut touched = false;
        if late_s > 0.0 {
            self.flight.set_servo_rates(&self.rates_in_force)?;
            touched = self.flight.advance(late_s);
        }
        if !touched {
            self.flight.set_servo_rates(rates)?;
            touched = self.flight.advance(self.dt - late_s);
        }
        self.rates_in_force = *rates;
        let e = self.flight.energy().total_j();
        let mut reward = self.cfg.reward.energy_cost(e - self.energy_so_far);
        self.energy_so_far = e;
        let truncated = !touched && self.flight.time_s() >= self.cfg.max_time_s - 1e-12;
        if touched {
            reward += self.cfg.reward.terminal(&self.touchdown_pose());
        }
        // With the rapier landing, touch-down hands over instead of ending.
        let mut terminated = touched;
        if let (true, Some(cfg)) = (touched, self.cfg.landing) {
            let mut landing = Landing::start(&self.flight, cfg)?;
            landing.set_servo_rates(rates);
            terminated = landing.is_over();
            if terminated {
                reward += self.landing_reward(&landing.report());
            }
            self.landing = Some(landing);
        }
        Ok((reward, terminated, truncated))
    }

    /// A control step of the landing phase, the servos following `rates` (or
    /// holding): (reward, whether the landing is over).
    fn step_landing(&mut self, rates: &[f64; ACT_DIM]) -> Result<(f64, bool), EnvError> {
        let landing = self.landing.as_mut().expect("in the landing phase");
        landing.set_servo_rates(rates);
        let before = landing.work_j();
        let over = landing.advance(self.dt)?;
        let work = landing.work_j() - before;
        let report = over.then(|| landing.report());
        let mut reward = self.cfg.reward.energy_cost(work);
        if let Some(r) = report {
            reward += self.landing_reward(&r);
        }
        Ok((reward, over))
    }

    fn landing_reward(&self, report: &LandingReport) -> f64 {
        if report.on_feet {
            self.cfg.reward.on_feet
        } else {
            0.0
        }
    }

    fn touchdown_pose(&self) -> TouchDownPose {
        let [tf, tb] = self.flight.tilts_deg();
        let first = self.flight.touchdown().map(|t| t.body);
        TouchDownPose {
            tilt_front_deg: tf,
            tilt_back_deg: tb,
            joints_rad: self.flight.joint_angles(),
            joint_rates_rad_s: self.flight.joint_rates(),
            feet_first: matches!(first, Some(FORE_LEGS) | Some(HIND_LEGS)),
        }
    }

    fn outcome(&self) -> EpisodeOutcome {
        let s = self.flight.summary();
        EpisodeOutcome {
            flip_deg: s.flip_deg,
            tilt_front_deg: s.tilt_front_deg,
            tilt_back_deg: s.tilt_back_deg,
            energy: s.energy,
            touchdown_s: s.touchdown.map(|t| t.time_s),
            first_contact: s.touchdown.map(|t| t.body),
            landing_ready: s.landing_ready,
            success: s.touchdown.is_some()
                && crate::reward::success_at(
                    crate::reward::SUCCESS_TILT_DEG,
                    &self.touchdown_pose(),
                ),
            episode_return: self.episode_return,
            length: self.steps,
            landing: self.landing.as_ref().map(|l| l.report()),
        }
    }

    /// The current observation (see [`crate::spaces::OBS_NAMES`]), as the
    /// sensors gave it at the last reset or step: of the flight, or of the
    /// rapier robot during the landing, clamped into the observation space
    /// (the gyro saturates at its full scale; see [`observation_space`]).
    pub fn observe(&self) -> [f32; OBS_DIM] {
        self.obs
    }

    /// Read the sensors: the next observation.
    fn measure(&mut self) -> [f32; OBS_DIM] {
        let truth = self.true_state();
        let mut obs = pack_observation(&self.sensors.measure(&truth));
        for ((o, lo), hi) in obs.iter_mut().zip(&self.obs_low).zip(&self.obs_high) {
            *o = o.clamp(*lo, *hi);
        }
        obs
    }

    /// The state now, exact (the height estimate is the sensors' to set).
    pub fn true_state(&self) -> ObservedState {
        if let Some(l) = &self.landing {
            return l.observed_state(self.flight.time_s());
        }
        let f = &self.flight;
        let t = f.time_s();
        ObservedState {
            joint_angles: f.joint_angles(),
            joint_rates: f.joint_rates(),
            front_gyro: f.front_gyro(),
            front_gravity: f.front_gravity_direction(),
            back_gravity: f.body_rotation(BACK).transpose() * Vector3::new(0.0, 0.0, -1.0),
            time_s: t,
            com_height_m: f.com_position_at(t).z,
            com_vertical_velocity_m_s: f.com_velocity_at(t).z,
            front_angular_momentum: f.body_rotation(FRONT).transpose()
                * f.initial_angular_momentum(),
            front_rotation: f.body_rotation(FRONT),
            estimated_height_m: 0.0,
            estimated_front_momentum: Vector3::zeros(),
            release_side: 0.0,
        }
    }

    /// This episode's sensor errors.
    pub fn sensor_errors(&self) -> &SensorDraw {
        self.sensors.draw()
    }

    /// Change the reward weights (from the next step on): for curricula.
    pub fn set_reward(&mut self, reward: RewardConfig) {
        self.cfg.reward = reward;
    }

    /// Change the release spread (from the next reset on): for curricula.
    /// A spread that cannot be sampled is refused and the old one kept.
    pub fn set_randomization(&mut self, randomization: Randomization) -> Result<(), EnvError> {
        randomization.check()?;
        self.cfg.randomization = randomization;
        self.set_bounds();
        Ok(())
    }

    /// The flight underneath (read-only).
    pub fn flight(&self) -> &Flight {
        &self.flight
    }

    /// The rapier landing of this episode, from touch-down on (with `landing` set).
    pub fn landing(&self) -> Option<&Landing> {
        self.landing.as_ref()
    }

    /// The four bodies' poses now: of the flight, or of the rapier robot
    /// during the landing.
    pub fn body_poses(&self) -> BodyPoses {
        match &self.landing {
            Some(l) => l.robot().body_poses(),
            None => self.flight.body_poses(),
        }
    }

    /// The robot now, drawn from the fixed [`Camera::DROP`]: `width` ×
    /// `height` RGB bytes, row-major from the top.
    pub fn render(&self, width: usize, height: usize) -> Vec<u8> {
        let cyl = cylinders(&self.cfg.model, &self.body_poses());
        render(&cyl, &Camera::DROP, width, height)
    }

    /// Whether the current episode has ended.
    pub fn is_done(&self) -> bool {
        self.done
    }
}

fn flight_config(cfg: &EnvConfig) -> FlightConfig {
    FlightConfig {
        max_step_s: cfg.max_step_s,
        ground: true,
        ..FlightConfig::default()
    }
}

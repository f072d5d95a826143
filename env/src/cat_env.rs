//! `CatEnv`: one robot, one release at a time, with Gymnasium's API shape.
//!
//! * `reset(seed) -> (obs, info)`, `step(action) -> StepResult { obs, reward,
//!   terminated, truncated, info }`, and [`Space`]s with bounds, shapes and names.
//! * Action: the five servo rates (servos 2, 3, 5, 7, 9), rad/s at the servo
//!   side ([`ActionMode::ServoRates`]) or scaled to [−1, 1] of each servo's rate
//!   limit ([`ActionMode::Normalized`]). Out-of-bounds actions are clipped and
//!   reported in `info`; NaN or infinity is an error and leaves the state as it was.
//! * Episode: MODEL.md's 2 m drop; terminated at touch-down, truncated at
//!   `max_time_s` if the robot never lands.
//! * Observation: see [`OBS_NAMES`]; indices below [`N_SENSOR_OBS`] are what the
//!   robot's own sensors give (encoders, gyroscope, attitude estimate, clock),
//!   the rest are privileged (known in simulation only).
//!
//! One step allocates nothing on the heap.

use crate::dynamics::{BACK, FORE_LEGS, FRONT, HIND_LEGS};
use crate::flight::{Energy, Flight, FlightConfig, FlightError, Release, DEFAULT_MAX_STEP_S};
use crate::landing::{Landing as RapierLanding, LandingConfig, LandingError, LandingReport};
use crate::model::RobotModel;
use crate::reward::{Landing, RewardConfig};
use nalgebra::{UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Length of an observation.
pub const OBS_DIM: usize = 27;
/// Observations 0..N_SENSOR_OBS come from the robot's own sensors.
pub const N_SENSOR_OBS: usize = 19;
/// Length of an action.
pub const ACT_DIM: usize = 5;

/// Every observation element, in order, with its unit, marked `[sensor]` or `[privileged]`.
///
/// The angular momentum (24..27) is what a spinning release leaves the robot
/// to cancel: conserved in flight (so taken exactly from the release), and
/// after touch-down the rapier robot's own. A real robot could estimate it
/// from its gyroscope, encoders and mass model; it is privileged because the
/// true masses vary from release to release.
pub const OBS_NAMES: [&str; OBS_DIM] = [
    "q2 fore-leg swing, rad [sensor]",
    "q3 hind-leg swing, rad [sensor]",
    "sin q5 front twist [sensor]",
    "cos q5 front twist [sensor]",
    "q7 waist bend, rad [sensor]",
    "sin q9 back twist [sensor]",
    "cos q9 back twist [sensor]",
    "q2 rate, rad/s [sensor]",
    "q3 rate, rad/s [sensor]",
    "q5 rate, rad/s [sensor]",
    "q7 rate, rad/s [sensor]",
    "q9 rate, rad/s [sensor]",
    "gyro x, front half axes, rad/s [sensor]",
    "gyro y, front half axes, rad/s [sensor]",
    "gyro z, front half axes, rad/s [sensor]",
    "gravity direction x, front half axes [sensor]",
    "gravity direction y, front half axes [sensor]",
    "gravity direction z, front half axes [sensor]",
    "time since release, s [sensor]",
    "centre of mass height above ground, m [privileged]",
    "centre of mass vertical velocity, m/s [privileged]",
    "gravity direction x, back half axes [privileged]",
    "gravity direction y, back half axes [privileged]",
    "gravity direction z, back half axes [privileged]",
    "angular momentum about the centre of mass x, front half axes, kg m²/s [privileged]",
    "angular momentum about the centre of mass y, front half axes, kg m²/s [privileged]",
    "angular momentum about the centre of mass z, front half axes, kg m²/s [privileged]",
];

/// The robot's mirror symmetry (through S's x-z plane: world y, the twists
/// q5 and q9 and their rates reversed) acting on an observation: element i of
/// the mirrored state's observation is `MIRROR_OBS_SIGN[i]` times element i of
/// this one's. Polar vectors in a half's axes (gravity) flip their y, axial
/// ones (the gyro) their x and z. Tested as an exact symmetry of the dynamics
/// (`tests/env_api.rs`). Trainers use it to augment their data.
pub const MIRROR_OBS_SIGN: [f32; OBS_DIM] = [
    1.0, 1.0, -1.0, 1.0, 1.0, -1.0, 1.0, // q2, q3, sin q5, cos q5, q7, sin q9, cos q9
    1.0, 1.0, -1.0, 1.0, -1.0, // joint rates
    -1.0, 1.0, -1.0, // gyro
    1.0, -1.0, 1.0, // gravity, front axes
    1.0, 1.0, 1.0, // time, height, vertical velocity
    1.0, -1.0, 1.0, // gravity, back axes
    -1.0, 1.0, -1.0, // angular momentum (axial), front axes
];

/// The mirror symmetry acting on an action: the twist rates reversed.
pub const MIRROR_ACT_SIGN: [f32; ACT_DIM] = [1.0, 1.0, -1.0, 1.0, -1.0];

/// Names of the action elements.
pub const ACT_NAMES: [&str; ACT_DIM] = [
    "servo 2 rate (fore legs), rad/s",
    "servo 3 rate (hind legs), rad/s",
    "servo 5 rate (front twist), rad/s",
    "servo 7 rate (waist bend), rad/s",
    "servo 9 rate (back twist), rad/s",
];

/// A box space: bounds per element (infinite where unbounded), and names.
#[derive(Debug, Clone, PartialEq)]
pub struct Space {
    pub low: Vec<f32>,
    pub high: Vec<f32>,
    pub names: Vec<&'static str>,
}

impl Space {
    pub fn shape(&self) -> [usize; 1] {
        [self.low.len()]
    }
    /// Whether `x` lies in the box.
    pub fn contains(&self, x: &[f32]) -> bool {
        x.len() == self.low.len()
            && x.iter()
                .zip(self.low.iter().zip(&self.high))
                .all(|(v, (l, h))| *v >= *l && *v <= *h)
    }
}

/// How actions are read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ActionMode {
    /// Servo rates, rad/s at the servo side, within each servo's rate limit.
    ServoRates,
    /// [−1, 1], scaled to each servo's rate limit (for trainers).
    Normalized,
}

/// Release randomisation: each spread is uniform; zero means exact.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Randomization {
    /// Roll about world x away from upside down (180°), ± degrees.
    pub roll_deg: f64,
    /// Pitch about world y, ± degrees.
    pub pitch_deg: f64,
    /// Initial spin magnitude up to this, about a uniformly random axis, rad/s.
    pub spin_rad_s: f64,
    /// Centre-of-mass drop height range, m.
    pub drop_height_m: [f64; 2],
    /// Relative spread of every mass, ± fraction.
    pub mass_spread: f64,
    /// Relative spread of every servo rate limit, ± fraction.
    pub servo_limit_spread: f64,
}

impl Randomization {
    /// MODEL.md's exact release.
    pub const PAPER: Randomization = Randomization {
        roll_deg: 0.0,
        pitch_deg: 0.0,
        spin_rad_s: 0.0,
        drop_height_m: [2.0, 2.0],
        mass_spread: 0.0,
        servo_limit_spread: 0.0,
    };
    /// Roll 180 ± 45°, pitch ± 20°, spin up to 1 rad/s, drop 1.2 to 3 m, masses ± 10 %.
    pub const ROBUST: Randomization = Randomization {
        roll_deg: 45.0,
        pitch_deg: 20.0,
        spin_rad_s: 1.0,
        drop_height_m: [1.2, 3.0],
        mass_spread: 0.1,
        servo_limit_spread: 0.0,
    };

    /// The spread a fraction `s` of the way from `self` to `other`: every
    /// spread and both drop-height bounds linearly (for curricula that widen
    /// the releases from [`Randomization::PAPER`] to a preset). `s` is clamped
    /// to [0, 1].
    pub fn lerp(&self, other: &Randomization, s: f64) -> Randomization {
        let s = s.clamp(0.0, 1.0);
        let l = |a: f64, b: f64| a + s * (b - a);
        Randomization {
            roll_deg: l(self.roll_deg, other.roll_deg),
            pitch_deg: l(self.pitch_deg, other.pitch_deg),
            spin_rad_s: l(self.spin_rad_s, other.spin_rad_s),
            drop_height_m: [
                l(self.drop_height_m[0], other.drop_height_m[0]),
                l(self.drop_height_m[1], other.drop_height_m[1]),
            ],
            mass_spread: l(self.mass_spread, other.mass_spread),
            servo_limit_spread: l(self.servo_limit_spread, other.servo_limit_spread),
        }
    }

    /// Why this spread cannot be sampled, if it cannot.
    fn check(&self) -> Result<(), EnvError> {
        let [h0, h1] = self.drop_height_m;
        if h0 <= h1
            && h0 > 0.0
            && (0.0..1.0).contains(&self.mass_spread)
            && (0.0..1.0).contains(&self.servo_limit_spread)
            && self.spin_rad_s >= 0.0
            && self.roll_deg >= 0.0
            && self.pitch_deg >= 0.0
        {
            Ok(())
        } else {
            Err(EnvError::Config(format!("bad randomisation {self:?}")))
        }
    }

    /// A preset by name: `paper` or `robust`.
    pub fn preset(name: &str) -> Option<Randomization> {
        match name {
            "paper" => Some(Self::PAPER),
            "robust" => Some(Self::ROBUST),
            _ => None,
        }
    }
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
    #[error("invalid environment config: {0}")]
    Config(String),
    #[error(transparent)]
    Flight(#[from] FlightError),
    #[error(transparent)]
    Landing(#[from] LandingError),
}

/// MODEL.md's figures at the end of an episode.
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
    /// MODEL.md's success at the reward's `success_tilt_deg`.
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
    landing: Option<RapierLanding>,
}

impl CatEnv {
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
        cfg.randomization.check()?;
        if let Some(l) = &cfg.landing {
            l.validate()?;
        }
        let flight = Flight::new(&cfg.model, &Release::paper(), flight_config(&cfg))?;
        Ok(CatEnv {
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
        })
    }

    pub fn config(&self) -> &EnvConfig {
        &self.cfg
    }

    /// The observation space.
    pub fn observation_space(&self) -> Space {
        let inf = f32::INFINITY;
        let lim = self
            .cfg
            .model
            .joint_rate_limits()
            .map(|v| v as f32 * (1.0 + self.cfg.randomization.servo_limit_spread as f32));
        let [l, u] = self.cfg.model.limits.leg_swing_rad.map(|v| v as f32);
        let [wl, wu] = self.cfg.model.limits.waist_bend_rad.map(|v| v as f32);
        // An impact can force joints past their servo's rate and (rapier's soft)
        // joint limits: with a landing phase those bounds are open.
        let (lim, [l, u], [wl, wu]) = match self.cfg.landing {
            None => (lim, [l, u], [wl, wu]),
            Some(_) => ([inf; 5], [-inf, inf], [-inf, inf]),
        };
        let t_max = self.cfg.max_time_s + self.cfg.landing.map_or(0.0, |l| l.duration_s);
        let t_max = t_max as f32 + self.dt as f32;
        // Fixed-size arrays, in OBS_NAMES' order, so a bound cannot go missing.
        #[rustfmt::skip]
        let low: [f32; OBS_DIM] = [
            l, l, -1.0, -1.0, wl, -1.0, -1.0, // joints
            -lim[0], -lim[1], -lim[2], -lim[3], -lim[4], // joint rates
            -inf, -inf, -inf, -1.0, -1.0, -1.0, // gyro, front gravity
            0.0, 0.0, -inf, // time, height, vertical velocity
            -1.0, -1.0, -1.0, // back gravity
            -inf, -inf, -inf, // angular momentum
        ];
        #[rustfmt::skip]
        let high: [f32; OBS_DIM] = [
            u, u, 1.0, 1.0, wu, 1.0, 1.0,
            lim[0], lim[1], lim[2], lim[3], lim[4],
            inf, inf, inf, 1.0, 1.0, 1.0,
            t_max, inf, inf,
            1.0, 1.0, 1.0,
            inf, inf, inf,
        ];
        Space {
            low: low.to_vec(),
            high: high.to_vec(),
            names: OBS_NAMES.to_vec(),
        }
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
        let (model, release) = self.sample_release();
        self.start(model, release)?;
        Ok((self.observe(), ResetInfo { release, model }))
    }

    /// Start an episode from a given robot and release instead of a sampled one
    /// (Gymnasium's `reset` with options). The environment's random stream is
    /// left as it was.
    pub fn reset_to(
        &mut self,
        model: &RobotModel,
        release: &Release,
    ) -> Result<[f32; OBS_DIM], EnvError> {
        model.validate().map_err(FlightError::from)?;
        self.start(*model, *release)?;
        Ok(self.observe())
    }

    fn start(&mut self, model: RobotModel, release: Release) -> Result<(), EnvError> {
        self.flight = Flight::new(&model, &release, flight_config(&self.cfg))?;
        self.servo_limits = model.servos.rate_limit_rad_s;
        self.energy_so_far = 0.0;
        self.episode_return = 0.0;
        self.steps = 0;
        self.done = false;
        self.landing = None;
        Ok(())
    }

    fn sample_release(&mut self) -> (RobotModel, Release) {
        let r = self.cfg.randomization;
        let mut model = self.cfg.model;
        let rng = &mut self.rng;
        let spread = |v: &mut f64, s: f64, rng: &mut ChaCha8Rng| {
            if s > 0.0 {
                *v *= 1.0 + rng.random_range(-s..=s);
            }
        };
        spread(&mut model.torso.mass_kg, r.mass_spread, rng);
        spread(&mut model.legs.mass_kg, r.mass_spread, rng);
        for v in model.servos.rate_limit_rad_s.iter_mut() {
            spread(v, r.servo_limit_spread, rng);
        }
        let uniform = |a: f64, rng: &mut ChaCha8Rng| {
            if a > 0.0 {
                rng.random_range(-a..=a)
            } else {
                0.0
            }
        };
        let roll = std::f64::consts::PI + uniform(r.roll_deg, rng).to_radians();
        let pitch = uniform(r.pitch_deg, rng).to_radians();
        let mut release = Release::paper();
        release.attitude = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), pitch)
            * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), roll);
        if r.spin_rad_s > 0.0 {
            // Uniform direction (normalised Gaussian), uniform magnitude.
            let d = loop {
                let v = Vector3::from_fn(|_, _| rng.random_range(-1.0..=1.0));
                let n = v.norm();
                if n > 1e-3 && n <= 1.0 {
                    break v / n;
                }
            };
            release.spin_rad_s = d * rng.random_range(0.0..=r.spin_rad_s);
        }
        let [h0, h1] = r.drop_height_m;
        release.com_height_m = if h1 > h0 {
            rng.random_range(h0..=h1)
        } else {
            h0
        };
        (model, release)
    }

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
            return Err(EnvError::EpisodeOver);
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
        self.flight.set_servo_rates(rates)?;
        let touched = self.flight.advance(self.dt);
        let e = self.flight.energy().total_j();
        let mut reward = self.cfg.reward.energy_cost(e - self.energy_so_far);
        self.energy_so_far = e;
        let truncated = !touched && self.flight.time_s() >= self.cfg.max_time_s - 1e-12;
        if touched {
            reward += self.cfg.reward.terminal(&self.touchdown_landing());
        }
        // With the rapier landing, touch-down hands over instead of ending.
        let mut terminated = touched;
        if let (true, Some(cfg)) = (touched, self.cfg.landing) {
            let mut landing = RapierLanding::start(&self.flight, cfg)?;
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

    fn touchdown_landing(&self) -> Landing {
        let [tf, tb] = self.flight.tilts_deg();
        let first = self.flight.touchdown().map(|t| t.body);
        Landing {
            tilt_front_deg: tf,
            tilt_back_deg: tb,
            joints_rad: self.flight.joint_angles(),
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
            success: s.touchdown.is_some() && self.cfg.reward.is_success(&self.touchdown_landing()),
            episode_return: self.episode_return,
            length: self.steps,
            landing: self.landing.as_ref().map(|l| l.report()),
        }
    }

    /// The current observation (see [`OBS_NAMES`]): of the flight, or of the
    /// rapier robot during the landing.
    pub fn observe(&self) -> [f32; OBS_DIM] {
        if let Some(l) = &self.landing {
            return l.observation(self.flight.time_s());
        }
        let f = &self.flight;
        let t = f.time_s();
        pack_observation(&ObservedState {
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
        })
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
        Ok(())
    }

    /// The flight underneath (read-only).
    pub fn flight(&self) -> &Flight {
        &self.flight
    }

    /// The rapier landing of this episode, from touch-down on (with `landing` set).
    pub fn landing(&self) -> Option<&RapierLanding> {
        self.landing.as_ref()
    }

    /// Whether the current episode has ended.
    pub fn is_done(&self) -> bool {
        self.done
    }
}

/// What an observation is made of, whichever simulator holds the state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObservedState {
    /// q2, q3, q5, q7, q9, rad.
    pub joint_angles: [f64; 5],
    /// Their rates, rad/s.
    pub joint_rates: [f64; 5],
    /// The front half's angular velocity in its own axes, rad/s.
    pub front_gyro: Vector3<f64>,
    /// Unit gravity direction in the front half's axes.
    pub front_gravity: Vector3<f64>,
    /// Unit gravity direction in the back half's axes.
    pub back_gravity: Vector3<f64>,
    /// Time since release, s.
    pub time_s: f64,
    pub com_height_m: f64,
    pub com_vertical_velocity_m_s: f64,
    /// Angular momentum about the centre of mass in the front half's axes, kg m²/s.
    pub front_angular_momentum: Vector3<f64>,
}

/// The observation vector of [`OBS_NAMES`].
pub fn pack_observation(s: &ObservedState) -> [f32; OBS_DIM] {
    let (q, qd, gyro) = (s.joint_angles, s.joint_rates, s.front_gyro);
    let (g_f, g_b, l_f) = (s.front_gravity, s.back_gravity, s.front_angular_momentum);
    let unit = |v: f64| v.clamp(-1.0, 1.0) as f32;
    [
        q[0] as f32,
        q[1] as f32,
        unit(q[2].sin()),
        unit(q[2].cos()),
        q[3] as f32,
        unit(q[4].sin()),
        unit(q[4].cos()),
        qd[0] as f32,
        qd[1] as f32,
        qd[2] as f32,
        qd[3] as f32,
        qd[4] as f32,
        gyro.x as f32,
        gyro.y as f32,
        gyro.z as f32,
        unit(g_f.x),
        unit(g_f.y),
        unit(g_f.z),
        s.time_s as f32,
        s.com_height_m as f32,
        s.com_vertical_velocity_m_s as f32,
        unit(g_b.x),
        unit(g_b.y),
        unit(g_b.z),
        l_f.x as f32,
        l_f.y as f32,
        l_f.z as f32,
    ]
}

fn flight_config(cfg: &EnvConfig) -> FlightConfig {
    FlightConfig {
        max_step_s: cfg.max_step_s,
        ground: true,
        ..FlightConfig::default()
    }
}

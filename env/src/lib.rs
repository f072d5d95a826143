//! # cat_env: the free-falling cat robot
//!
//! The robot of "Effect of Swing Legs on Turning Motion of a Free-Falling Cat
//! Robot" as `docs/model.md` pins it down, with exact flight dynamics and a
//! gym-style environment. It knows nothing of policies or training.
//!
//! The physics:
//! * [`model`]: the robot as data (TOML, validation).
//! * [`gear`]: the landing gear: sprung, damped feet on a crossbar, and the legs' mass with it.
//! * [`servo`]: the servo model (rate commands, acceleration and joint limits), solved exactly.
//! * [`dynamics`]: kinematics, locked inertia, shape momentum, inverse dynamics.
//! * [`flight`]: release to touch-down: the integrator, energy, touch-down.
//! * [`io`]: writing files whole (atomically).
//! * [`table`]: open-loop servo tables (CSV), flown with a step boundary at every row.
//! * [`metrics`]: flip angle, landing tilt, landing-ready.
//! * [`rapier_robot`]: the robot as a rapier3d multibody.
//! * [`landing`]: rapier3d after touch-down: the impact, the servos, the report.
//! * [`render`]: a picture of the robot (its cylinders ray-cast, shaded, over the ground).
//!
//! The environment:
//! * [`spaces`]: the observation and action spec (names, bounds, mirror signs, packing).
//! * [`release`]: release randomisation.
//! * [`sensors`]: the errors of the robot's own sensors, and its firmware's estimate.
//! * [`reward`]: the reward and its weights.
//! * [`cat_env`]: [`CatEnv`], one robot with Gymnasium's API shape.
//! * [`vec_env`]: [`VecEnv`], N environments stepped in parallel.

pub mod cat_env;
pub mod description;
mod draw;
pub mod dynamics;
pub mod flight;
pub mod gear;
pub mod io;
pub mod landing;
pub mod metrics;
pub mod model;
pub mod rapier_robot;
pub mod release;
pub mod render;
pub mod reward;
pub mod sensors;
pub mod servo;
pub mod spaces;
pub mod table;
pub mod vec_env;

pub use cat_env::{
    ActionMode, CatEnv, EnvConfig, EnvError, EpisodeOutcome, ResetInfo, StepInfo, StepResult,
    TracePoint,
};
pub use flight::{Energy, Flight, FlightConfig, FlightError, FlightSummary, Release, TouchDown};
pub use gear::LandingGear;
pub use landing::{Landing, LandingConfig, LandingError, LandingReport, LandingServos};
pub use model::RobotModel;
pub use nalgebra;
pub use rapier_robot::{RapierRobot, RapierRobotConfig};
pub use release::{Preset, Randomization};
pub use reward::RewardConfig;
pub use sensors::{ObservedState, SensorDraw, SensorErrors, Sensors};
pub use spaces::{
    is_onboard, Space, ACT_DIM, ACT_NAMES, MIRROR_ACT_SIGN, MIRROR_OBS_SIGN, N_SENSOR_OBS,
    OBS_ANGULAR_MOMENTUM, OBS_DIM, OBS_HEIGHT_ESTIMATE, OBS_MOMENTUM_ESTIMATE, OBS_NAMES,
    OBS_RELEASE_SIDE,
};
pub use table::ServoTable;
pub use vec_env::VecEnv;

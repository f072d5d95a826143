//! # cat_env: the free-falling cat robot
//!
//! The robot of "Effect of Swing Legs on Turning Motion of a Free-Falling Cat
//! Robot" as `shared/MODEL.md` pins it down, with exact flight dynamics and a
//! gym-style environment.
//!
//! * [`model`]: the robot as data (TOML, validation).
//! * [`servo`]: the servo model (rate commands, acceleration and joint limits), solved exactly.
//! * [`dynamics`]: kinematics, locked inertia, shape momentum, inverse dynamics.
//! * [`flight`]: release to touch-down: the integrator, energy, touch-down.
//! * [`metrics`]: flip angle, landing tilt, landing-ready.
//! * [`landing`]: rapier3d after touch-down, and rapier as a second opinion on the flight.

pub mod dynamics;
pub mod flight;
pub mod landing;
pub mod metrics;
pub mod model;
pub mod servo;

pub use flight::{Energy, Flight, FlightConfig, FlightError, FlightSummary, Release, TouchDown};
pub use model::RobotModel;
pub use nalgebra;
pub mod cat_env;
pub mod reward;
pub mod vec_env;

pub use cat_env::{
    ActionMode, CatEnv, EnvConfig, EnvError, EpisodeOutcome, Randomization, ResetInfo, Space,
    StepResult,
};
pub use vec_env::VecEnv;

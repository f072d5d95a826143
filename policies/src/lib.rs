//! # cat_policies: schedules and policies for the cat robot
//!
//! * [`table`]: open-loop servo tables (CSV), the firmware's format.
//! * [`paper`]: the paper's hand-tuned schedule and its family.
//! * [`rollout`]: flying an open-loop table exactly.

pub mod io;
pub mod paper;
pub mod rollout;
pub mod table;

pub use paper::PaperSchedule;
pub use rollout::{fly_table, Ending};
pub use table::ServoTable;
pub mod evaluate;
pub mod learned;
pub mod plot;
pub mod report;
pub mod search;
pub mod sweep;
pub mod theory;

pub use evaluate::Policy;
pub use learned::LearnedPolicy;
pub mod export;

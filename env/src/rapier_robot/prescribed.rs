//! Rapier as a second opinion on the flight: the joints driven by rapier's
//! own velocity motors along an exact shape trajectory, so that rapier's
//! multibody integrates the attitude.

use super::{LandingError, RapierRobot, RapierRobotConfig};
use crate::dynamics::FRONT;
use crate::flight::{Flight, FlightConfig, Release};
use crate::metrics::{belly_normal, FlipTracker};
use crate::model::RobotModel;
use crate::table::{drive_table, ServoTable};

impl RapierRobot {
    /// Fly a prescribed shape trajectory with rapier's velocity motors: at each
    /// step the motors are told to reach `shape(t + dt)` (angles, rad) from where
    /// the joints are. Returns the flip angle (docs/model.md, degrees) after `duration`.
    /// `shape` also sees the robot before each step (to record it).
    pub fn fly_prescribed(
        &mut self,
        duration: f64,
        mut shape: impl FnMut(f64, &RapierRobot) -> [f64; 5],
    ) -> f64 {
        let n = (duration / self.params.dt).round() as usize;
        let mut flip = FlipTracker::new(&belly_normal(&self.body_rotation(FRONT)));
        for k in 0..n {
            let t_next = (k + 1) as f64 * self.params.dt;
            let target = shape(t_next, self);
            let q = self.angles;
            let rates: [f64; 5] = std::array::from_fn(|j| (target[j] - q[j]) / self.params.dt);
            self.set_velocity_motors(Some(&rates));
            self.step();
            flip.sample(&belly_normal(&self.body_rotation(FRONT)));
        }
        self.set_velocity_motors(None);
        flip.flip_deg()
    }
}

/// `table` flown by rapier3d without a ground, for `t_end` s: rapier's
/// multibody integrates the attitude while its velocity motors follow the
/// exact shape trajectory ([`RapierRobot::fly_prescribed`]). Returns rapier's
/// flip angle, degrees; `observe` sees the robot before each step.
pub fn rapier_flip(
    model: &RobotModel,
    release: &Release,
    table: &ServoTable,
    t_end: f64,
    cfg: RapierRobotConfig,
    mut observe: impl FnMut(&RapierRobot),
) -> Result<f64, LandingError> {
    let free_fall = FlightConfig {
        ground: false,
        ..FlightConfig::default()
    };
    let mut shape = Flight::new(model, release, free_fall).map_err(LandingError::Flight)?;
    let mut robot = RapierRobot::from_flight(&shape, cfg)?;
    let mut failed = None;
    let flip = robot.fly_prescribed(t_end, |t, r| {
        observe(r);
        if let Err(e) = drive_table(&mut shape, table, t) {
            failed.get_or_insert(e);
        }
        shape.joint_angles()
    });
    match failed {
        Some(e) => Err(LandingError::Flight(e)),
        None => Ok(flip),
    }
}

//! Flying an open-loop servo table exactly: a step boundary at every row.

use crate::table::ServoTable;
use cat_env::landing::{RapierRobot, RapierRobotConfig};
use cat_env::{Flight, FlightConfig, FlightError, FlightSummary, Release, RobotModel};

/// How a release ends.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Ending {
    /// The 2 m drop: fly until touch-down (or `max_time_s` if it never lands).
    TouchDown { max_time_s: f64 },
    /// No ground: fly to this time.
    FreeFall { time_s: f64 },
}

impl Ending {
    /// MODEL.md's 2 m drop, with a 3 s cap on the flight.
    pub const DROP: Ending = Ending::TouchDown { max_time_s: 3.0 };
}

/// Drive `flight` with `table` until `t_end` or touch-down.
pub fn drive_table(flight: &mut Flight, table: &ServoTable, t_end: f64) -> Result<(), FlightError> {
    while flight.touchdown().is_none() && t_end - flight.time_s() > 1e-13 {
        let t = flight.time_s();
        // The flight's clock may stop an ulp short of a row: the row in force and
        // the next switch come from one tolerant index.
        let k = table.times_s.partition_point(|&s| s <= t + 1e-12);
        flight.set_servo_rates(&if k == 0 { [0.0; 5] } else { table.rates[k - 1] })?;
        let next = table
            .times_s
            .get(k)
            .copied()
            .unwrap_or(f64::INFINITY)
            .min(t_end);
        flight.advance(next - t);
    }
    Ok(())
}

/// One release flown with an open-loop table; the figures of MODEL.md.
pub fn fly_table(
    model: &RobotModel,
    release: &Release,
    table: &ServoTable,
    ending: Ending,
    max_step_s: f64,
) -> Result<(FlightSummary, Flight), FlightError> {
    let (ground, t_end) = match ending {
        Ending::TouchDown { max_time_s } => (true, max_time_s),
        Ending::FreeFall { time_s } => (false, time_s),
    };
    let cfg = FlightConfig {
        max_step_s,
        ground,
        ..FlightConfig::default()
    };
    let mut flight = Flight::new(model, release, cfg)?;
    drive_table(&mut flight, table, t_end)?;
    Ok((flight.summary(), flight))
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
) -> anyhow::Result<f64> {
    let free_fall = FlightConfig {
        ground: false,
        ..FlightConfig::default()
    };
    let mut shape = Flight::new(model, release, free_fall)?;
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
        Some(e) => Err(e.into()),
        None => Ok(flip),
    }
}

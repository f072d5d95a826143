//! # spaces: the observation and action spec
//!
//! What the environment shows and takes, element by element: [`OBS_NAMES`]
//! (each tagged `[sensor]`, `[privileged]` or `[estimate]`) and [`ACT_NAMES`], their
//! [`Space`]s with bounds, the mirror symmetry's signs, and
//! [`pack_observation`], which turns an [`ObservedState`] into the
//! observation vector. Both simulators use it: the exact flight
//! ([`crate::cat_env`]) and the rapier landing ([`crate::landing`]).
//!
//! Frames: "front half axes" are F's body axes (`docs/model.md`, Geometry);
//! gravity directions are unit vectors; rates are rad/s.

use crate::model::RobotModel;
use crate::release::Randomization;
use crate::sensors::ObservedState;

/// Length of an observation.
pub const OBS_DIM: usize = 32;
/// Observations 0..N_SENSOR_OBS come from the robot's own sensors.
pub const N_SENSOR_OBS: usize = 19;
/// Length of an action.
pub const ACT_DIM: usize = 5;

/// Where groups of [`OBS_NAMES`] start, so that code and tests need no raw indices.
pub const OBS_GYRO: usize = 12;
/// Gravity direction in the front half's axes (3 elements).
pub const OBS_FRONT_GRAVITY: usize = 15;
/// Time since release.
pub const OBS_TIME: usize = 18;
/// Centre-of-mass height above the ground (then its vertical velocity).
pub const OBS_COM_HEIGHT: usize = 19;
/// Gravity direction in the back half's axes (3 elements).
pub const OBS_BACK_GRAVITY: usize = 21;
/// Angular momentum about the centre of mass, front half's axes (3 elements).
pub const OBS_ANGULAR_MOMENTUM: usize = 24;
/// The firmware's height estimate.
pub const OBS_HEIGHT_ESTIMATE: usize = 27;
/// The firmware's angular momentum estimate, front half's axes (3 elements).
pub const OBS_MOMENTUM_ESTIMATE: usize = 28;
/// The firmware's release side, +1 or −1.
pub const OBS_RELEASE_SIDE: usize = 31;

/// Every observation element, in order, with its unit, tagged `[sensor]`
/// (the robot's encoders, gyroscope, attitude estimate and clock, with the
/// errors of [`crate::sensors`]), `[privileged]` (exact, known in simulation
/// only) or `[estimate]` (what the robot's firmware computes from its
/// sensors: see [`crate::sensors::Sensors::measure`]). A policy
/// the robot can run reads only `[sensor]` and `[estimate]` elements
/// ([`is_onboard`]).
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
    "height above ground from the release range and the clock, m [estimate]",
    "angular momentum x from the release gyro and the attitude estimate, front half axes, kg m²/s [estimate]",
    "angular momentum y from the release gyro and the attitude estimate, front half axes, kg m²/s [estimate]",
    "angular momentum z from the release gyro and the attitude estimate, front half axes, kg m²/s [estimate]",
    "release side, +1 or -1: the sign of the gravity direction y at release, front half axes [estimate]",
];

/// Whether observation element `i` is one the robot has on board
/// (`[sensor]` or `[estimate]`).
pub fn is_onboard(i: usize) -> bool {
    !OBS_NAMES[i].ends_with("[privileged]")
}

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
    1.0,  // height estimate
    -1.0, 1.0, -1.0, // angular momentum estimate (axial), front axes
    -1.0, // release side: the sign of a polar y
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
        s.estimated_height_m as f32,
        s.estimated_front_momentum.x as f32,
        s.estimated_front_momentum.y as f32,
        s.estimated_front_momentum.z as f32,
        s.release_side as f32,
    ]
}

/// The gyroscope's full scale, rad/s: ±4000 °/s, the widest range of MEMS
/// IMUs (e.g. TDK ICM-42686-P). The gyro observation saturates there. Random
/// actions reach 30 rad/s in flight and 53 rad/s in a landing's impact.
pub const GYRO_FULL_SCALE_RAD_S: f32 = 69.81;

/// The declared range of the privileged angular momentum, ± kg m²/s. In
/// flight it is the release's, at most 0.05 kg m²/s in the `robust` preset;
/// random actions reach 1.55 kg m²/s in a landing's impact.
pub const ANGULAR_MOMENTUM_RANGE: f32 = 5.0;

/// The observation space of a robot `model` released by `randomization`,
/// whose episodes last at most `t_max_s`, and (`with_landing`) go on through
/// a rapier landing. Every bound is finite without a landing:
/// * joints and their rates: the joint limits and servo rate limits (the
///   largest that `servo_limit_spread` draws);
/// * the gyro: its full scale, [`GYRO_FULL_SCALE_RAD_S`];
/// * height: from the ground to the highest release (the robot falls from
///   rest); vertical velocity: ± g `t_max_s`;
/// * angular momentum: ± [`ANGULAR_MOMENTUM_RANGE`];
/// * the height estimate: from 0 to the highest release and its range error;
/// * the angular momentum estimate: ± [`ANGULAR_MOMENTUM_RANGE`];
/// * the release side: ± 1.
///
/// An impact can force the joints past their servo's rate and (rapier's
/// soft) joint limits, and bounce the robot: with a landing those bounds are
/// open. [`crate::CatEnv`] clamps every observation into its space.
pub fn observation_space(
    model: &RobotModel,
    randomization: &Randomization,
    with_landing: bool,
    t_max_s: f32,
) -> Space {
    let t_max = t_max_s;
    let inf = f32::INFINITY;
    let lim = model
        .joint_rate_limits()
        .map(|v| v as f32 * (1.0 + randomization.servo_limit_spread as f32));
    let [l, u] = model.limits.leg_swing_rad.map(|v| v as f32);
    let [wl, wu] = model.limits.waist_bend_rad.map(|v| v as f32);
    let g = GYRO_FULL_SCALE_RAD_S;
    let am = ANGULAR_MOMENTUM_RANGE;
    let h_max = randomization.drop_height_m[1] as f32;
    let h_est_max = (randomization.drop_height_m[1] + randomization.sensors.range_error_m) as f32;
    let v_max = (crate::flight::GRAVITY as f32) * t_max;
    let (lim, [l, u], [wl, wu], h_max, v_max) = match with_landing {
        false => (lim, [l, u], [wl, wu], h_max, v_max),
        true => ([inf; 5], [-inf, inf], [-inf, inf], inf, inf),
    };
    // Fixed-size arrays, in OBS_NAMES' order, so a bound cannot go missing.
    #[rustfmt::skip]
    let low: [f32; OBS_DIM] = [
        l, l, -1.0, -1.0, wl, -1.0, -1.0, // joints
        -lim[0], -lim[1], -lim[2], -lim[3], -lim[4], // joint rates
        -g, -g, -g, -1.0, -1.0, -1.0, // gyro, front gravity
        0.0, 0.0, -v_max, // time, height, vertical velocity
        -1.0, -1.0, -1.0, // back gravity
        -am, -am, -am, // angular momentum
        0.0, // height estimate
        -am, -am, -am, // angular momentum estimate
        -1.0, // release side
    ];
    #[rustfmt::skip]
    let high: [f32; OBS_DIM] = [
        u, u, 1.0, 1.0, wu, 1.0, 1.0,
        lim[0], lim[1], lim[2], lim[3], lim[4],
        g, g, g, 1.0, 1.0, 1.0,
        t_max, h_max, v_max,
        1.0, 1.0, 1.0,
        am, am, am,
        h_est_max,
        am, am, am,
        1.0,
    ];
    Space {
        low: low.to_vec(),
        high: high.to_vec(),
        names: OBS_NAMES.to_vec(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_named_indices_point_at_their_elements() {
        let starts = |i: usize, what: &str| OBS_NAMES[i].starts_with(what);
        assert!(starts(OBS_GYRO, "gyro x") && starts(OBS_GYRO + 2, "gyro z"));
        assert!(starts(OBS_FRONT_GRAVITY, "gravity direction x, front"));
        assert!(starts(OBS_TIME, "time since release"));
        assert!(starts(OBS_COM_HEIGHT, "centre of mass height"));
        assert!(starts(OBS_BACK_GRAVITY + 2, "gravity direction z, back"));
        assert!(starts(OBS_ANGULAR_MOMENTUM, "angular momentum"));
        assert!(starts(OBS_HEIGHT_ESTIMATE, "height above ground"));
        assert_eq!(OBS_ANGULAR_MOMENTUM + 3, OBS_HEIGHT_ESTIMATE);
        assert_eq!(OBS_HEIGHT_ESTIMATE + 1, OBS_MOMENTUM_ESTIMATE);
        assert!(starts(OBS_MOMENTUM_ESTIMATE + 2, "angular momentum z from"));
        assert_eq!(OBS_MOMENTUM_ESTIMATE + 3, OBS_RELEASE_SIDE);
        assert!(starts(OBS_RELEASE_SIDE, "release side"));
        assert_eq!(OBS_RELEASE_SIDE + 1, OBS_DIM);
        // Every element is tagged: the sensor ones first, the estimates last.
        for (i, n) in OBS_NAMES.iter().enumerate() {
            let tag = match i {
                _ if i < N_SENSOR_OBS => "[sensor]",
                _ if i < OBS_HEIGHT_ESTIMATE => "[privileged]",
                _ => "[estimate]",
            };
            assert!(n.ends_with(tag), "{i}: {n}");
            assert_eq!(is_onboard(i), tag != "[privileged]");
        }
    }
}

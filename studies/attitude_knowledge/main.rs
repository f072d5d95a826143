//! How well the robot knows its own roll at touch-down. A still landing
//! stands only within a fraction of a degree of roll
//! (`studies/touchdown_envelope`: 0.1° already falls). A policy that
//! flies on the robot's sensors aims at what its attitude estimate calls
//! upright, so it lands tilted by that estimate's error. In free fall the
//! accelerometer reads zero: the error the estimate starts with at release
//! (the hand's levelling), and the gyro bias integrated since, cannot be
//! seen in flight.
//!
//! For robust releases (`Randomization::ROBUST`, `SensorErrors::ROBUST`),
//! this flies each release with its servos still to its touch-down time, and
//! measures, through the firmware's own `Sensors::measure`, the gravity
//! direction it believes at that instant while the front half is exactly
//! upright. The roll and pitch of that belief are the tilts a policy aiming
//! at "upright" would land with.
//!
//! `cargo run --release -p studies --bin attitude_knowledge [-- RELEASES]`
//! (default 20000) prints `studies/attitude_knowledge/output.md`.

use cat_env::flight::{Flight, FlightConfig};
use cat_env::nalgebra::{Matrix3, Vector3};
use cat_env::sensors::release_inertia;
use cat_env::ObservedState;
use cat_env::{Randomization, RobotModel, SensorErrors, Sensors};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

/// The release seed (the evaluation's, `policies eval --seed 12345`).
const SEED: u64 = 12345;

/// Roll and pitch of the believed gravity direction at touch-down, degrees,
/// for release `i`, with the front half exactly upright.
fn believed_tilt_deg(i: u64) -> (f64, f64, f64) {
    let base = RobotModel::paper();
    let mut rng = ChaCha8Rng::seed_from_u64(SEED ^ (i.wrapping_mul(0x9E37_79B9_7F4A_7C15)));
    let (model, release) = Randomization::ROBUST.sample(&base, &mut rng);
    let draw = SensorErrors::ROBUST.draw(&mut rng);
    let mut flight = Flight::new(&model, &release, FlightConfig::default()).unwrap();
    while flight.touchdown().is_none() {
        flight.advance(0.01);
    }
    let t_s = flight.touchdown().unwrap().time_s;
    let period_s = 0.02;
    let mut sensors = Sensors::new(
        draw,
        release.com_height_m,
        period_s,
        release_inertia(&base, &release.shape_rad),
    );
    let upright = Vector3::new(0.0, 0.0, -1.0);
    let truth = |time_s: f64| ObservedState {
        joint_angles: [0.0; 5],
        joint_rates: [0.0; 5],
        front_gyro: Vector3::zeros(),
        front_gravity: upright,
        back_gravity: upright,
        time_s,
        com_height_m: release.com_height_m,
        com_vertical_velocity_m_s: 0.0,
        front_angular_momentum: Vector3::zeros(),
        front_rotation: Matrix3::identity(),
        estimated_height_m: 0.0,
        estimated_front_momentum: Vector3::zeros(),
        release_side: 0.0,
    };
    sensors.measure(&truth(0.0));
    let g = sensors.measure(&truth(t_s)).front_gravity;
    // The belly normal is −z of the front half: roll turns gravity in y-z,
    // pitch in x-z.
    let roll = g.y.atan2(-g.z).to_degrees().abs();
    let pitch = g.x.atan2(-g.z).to_degrees().abs();
    (roll, pitch, t_s)
}

fn main() {
    let n: u64 = std::env::args()
        .nth(1)
        .map(|s| s.parse().expect("RELEASES must be a whole number"))
        .unwrap_or(20_000);
    let start = std::time::Instant::now();
    let tilts: Vec<(f64, f64, f64)> = (0..n).into_par_iter().map(believed_tilt_deg).collect();
    let frac = |f: &dyn Fn(&(f64, f64, f64)) -> bool| {
        100.0 * tilts.iter().filter(|x| f(x)).count() as f64 / n as f64
    };
    let mut rolls: Vec<f64> = tilts.iter().map(|x| x.0).collect();
    rolls.sort_by(f64::total_cmp);
    let q = |p: f64| rolls[((p * n as f64) as usize).min(rolls.len() - 1)];
    let (t_min, t_max) = tilts
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), x| (a.min(x.2), b.max(x.2)));

    println!("# How well the robot knows its roll at touch-down\n");
    println!(
        "`cargo run --release -p studies --bin attitude_knowledge -- {n}` ({:.1} s): {n} releases of the \
         `robust` preset (seed {SEED}), each flown still to its touch-down \
         ({t_min:.3} to {t_max:.3} s), its attitude estimate read by the \
         firmware's `Sensors::measure` with `SensorErrors::ROBUST` (2° at \
         release, ±1 °/s of gyro bias since). With the front half exactly \
         upright, the roll and pitch of the gravity direction it believes are \
         the tilts that a policy aiming at its own \"upright\" lands with.\n",
        start.elapsed().as_secs_f64()
    );
    println!("| believed roll error at touch-down | releases |");
    println!("|---|---|");
    for b in [0.1, 0.25, 0.5, 1.0, 2.0] {
        println!("| under {b}° | {:.1} % |", frac(&|x| x.0 < b));
    }
    println!(
        "| roll and pitch both under 0.1° | {:.1} % |",
        frac(&|x| x.0 < 0.1 && x.1 < 0.1)
    );
    println!(
        "\nRoll error: median {:.2}°, 90th percentile {:.2}°, largest {:.2}°.",
        q(0.5),
        q(0.9),
        rolls[rolls.len() - 1]
    );
}

//! Can the servos save a landing that a still robot loses? The robot arrives
//! belly down, legs out, servos still, at a roll about its long axis that
//! tips a still robot over (`studies/touchdown_envelope/output.md`). After
//! touch-down the servos follow a table of rate commands: five servos, five
//! segments of 60 ms (0 to 0.3 s), then holding. Separable CMA-ES searches
//! that table for each arrival, knowing the arrival exactly (an oracle, the
//! best any active landing could do from that state), and scores a table on
//! three contact settings at once (rapier substeps 16 and 32 at friction
//! 0.8, and 16 at friction 0.6), so that a table it finds does not stand by
//! a rounding of the contact. The best table is then landed on the five
//! settings of `docs/landing.md`'s contact study.
//!
//! `cargo run --release -p studies --bin active_landing [generations]`
//! (default 60) writes a Markdown table to stdout.

use cat_env::dynamics::{BACK, FRONT};
use cat_env::flight::{Flight, FlightConfig};
use cat_env::landing::{Landing, LandingConfig, LandingReport, LandingServos};
use cat_env::{Release, RobotModel};
use cat_policies::search::SepCmaEs;
use nalgebra::{UnitQuaternion, Vector3};
use rayon::prelude::*;

/// The table's segments after touch-down and each one's length, s.
const SEGMENTS: usize = 5;
const SEGMENT_S: f64 = 0.06;
/// The landing, as the task's: 1.0 s after touch-down.
const LANDING_S: f64 = 1.0;

/// The still robot's touch-down at `roll_deg` of roll from belly down.
fn touch_down(roll_deg: f64) -> Flight {
    let release = Release {
        attitude: UnitQuaternion::from_axis_angle(&Vector3::x_axis(), roll_deg.to_radians()),
        shape_rad: [0.0; 5],
        ..Release::paper()
    };
    let mut f = Flight::new(&RobotModel::paper(), &release, FlightConfig::default()).unwrap();
    while f.touchdown().is_none() {
        f.advance(0.01);
    }
    f
}

/// Land `f` with the servos following `x` (fractions of each servo's rate
/// limit, segment-major), on `substeps` and `friction`. Returns the report
/// and the worse half's tilt averaged over the landing, degrees (every 10 ms:
/// a fall that comes later scores better, which gives the search a slope).
fn land(
    f: &Flight,
    x: &[f64],
    stall_nm: f64,
    substeps: u32,
    friction: f64,
) -> (LandingReport, f64) {
    let limits = RobotModel::paper().servos.rate_limit_rad_s;
    let cfg = LandingConfig {
        duration_s: LANDING_S,
        stall_torque_nm: stall_nm,
        substeps,
        friction,
        servos: LandingServos::Follow,
        ..LandingConfig::default()
    };
    let mut l = Landing::start(f, cfg).unwrap();
    let (mut tilt_sum, mut samples) = (0.0, 0);
    let mut t = 0.0;
    while !l.is_over() {
        let seg = (t / SEGMENT_S) as usize;
        let rates: [f64; 5] = match seg < SEGMENTS {
            true => std::array::from_fn(|j| x[seg * 5 + j].clamp(-1.0, 1.0) * limits[j]),
            false => [0.0; 5],
        };
        l.set_servo_rates(&rates);
        t += 0.01;
        l.advance(0.01).unwrap();
        let [tf, tb] = l.robot().tilts_deg();
        tilt_sum += tf.max(tb);
        samples += 1;
    }
    (l.report(), tilt_sum / samples as f64)
}

/// 0 on its feet; else 1, plus the mean tilt as a fraction of 180°, plus ½
/// if a torso half rests on the ground, plus the kinetic energy left at the
/// end (up to 1 J) over 2 J: an upright robot sitting on its belly or still
/// rocking is nearer, not there.
fn miss(r: &LandingReport, mean_tilt_deg: f64) -> f64 {
    if r.on_feet {
        return 0.0;
    }
    let torso_down = if r.resting_on[FRONT] || r.resting_on[BACK] {
        0.5
    } else {
        0.0
    };
    1.0 + mean_tilt_deg.min(180.0) / 180.0 + torso_down + 0.5 * r.kinetic_energy_end_j.min(1.0)
}

/// Why a landing is not on its feet, in a few words.
fn outcome(r: &LandingReport) -> String {
    let worse = r.rest_tilt_front_deg.max(r.rest_tilt_back_deg);
    let upright = worse <= LandingConfig::default().rest_tilt_deg;
    let state = match (
        r.on_feet,
        r.at_rest,
        r.resting_on[FRONT] || r.resting_on[BACK],
    ) {
        (true, _, _) => "on its feet",
        (false, false, _) => "still moving",
        (false, true, true) if upright => "upright on a torso half",
        (false, true, _) if upright => "upright",
        (false, true, _) => "fallen",
    };
    format!(
        "{state} ({:.1}° / {:.1}°)",
        r.rest_tilt_front_deg, r.rest_tilt_back_deg
    )
}

const SEARCH_SETTINGS: [(u32, f64); 3] = [(16, 0.8), (32, 0.8), (16, 0.6)];
const CHECK_SETTINGS: [(u32, f64); 5] = [(16, 0.8), (32, 0.8), (64, 0.8), (16, 0.6), (16, 1.0)];

fn cost(f: &Flight, x: &[f64], stall_nm: f64) -> f64 {
    SEARCH_SETTINGS
        .iter()
        .map(|&(n, mu)| {
            let (r, mean_tilt) = land(f, x, stall_nm, n, mu);
            miss(&r, mean_tilt) + 1e-3 * r.energy_after_touchdown_j
        })
        .sum()
}

fn main() {
    let generations: usize = std::env::args()
        .nth(1)
        .map(|a| a.parse().expect("generations: a whole number"))
        .unwrap_or(60);
    println!("| roll at touch-down | stall torque | holding: on its feet (of 5 settings) | best table: on its feet (of 5) | best table at 16 substeps, friction 0.8 | its servo work after touch-down, J | evaluations |");
    println!("|---|---|---|---|---|---|---|");
    for stall_nm in [2.0, 1.0] {
        for roll_deg in [0.5, 2.0, 5.0] {
            let f = touch_down(roll_deg);
            let still = vec![0.0; SEGMENTS * 5];
            let mut es = SepCmaEs::new(still.clone(), 0.3, 7);
            let (mut best, mut best_cost) = (still.clone(), cost(&f, &still, stall_nm));
            let mut evals = 1;
            for _ in 0..generations {
                let xs = es.ask();
                let costs: Vec<f64> = xs.par_iter().map(|x| cost(&f, x, stall_nm)).collect();
                evals += xs.len();
                for (x, &c) in xs.iter().zip(&costs) {
                    if c < best_cost {
                        (best, best_cost) = (x.clone(), c);
                    }
                }
                es.tell(&xs, &costs);
                // On its feet at every search setting: found.
                if best_cost < 1.0 {
                    break;
                }
            }
            // Each table on every check setting, the first (16 substeps,
            // friction 0.8) shown.
            let checks = |x: &[f64]| -> Vec<LandingReport> {
                CHECK_SETTINGS
                    .par_iter()
                    .map(|&(n, mu)| land(&f, x, stall_nm, n, mu).0)
                    .collect()
            };
            let stands = |rs: &[LandingReport]| rs.iter().filter(|r| r.on_feet).count();
            let (held, found) = (checks(&still), checks(&best));
            let r = &found[0];
            println!(
                "| {roll_deg}° | {stall_nm} N m | {} | {} | {} | {:.3} | {evals} |",
                stands(&held),
                stands(&found),
                outcome(r),
                r.energy_after_touchdown_j
            );
        }
    }
}

//! Which touch-down states stay on their feet. A robot belly down, legs out
//! and waist straight, is dropped from the model's 2 m at a tilt about its
//! long axis (roll) or its lateral axis (pitch), with its servos still or
//! still turning at touch-down, and landed in rapier for 1.0 s with the
//! servos holding, at 1 and 2 N m of stall torque.
//!
//! A turning servo starts 0.1 s before touch-down (zero angular momentum, so
//! the body turns with it and the touch-down tilt is measured, not set): the
//! twist pair counter-rotating (q5 = +rate, q9 = −rate, as a counter-twisting
//! policy lands) or both legs swinging. The last rows drop the same still
//! robot twice, the second time with its servos stopped again 0.1 s before
//! touch-down: the same state to the last bits, its touch-down time one
//! rounding apart. `docs/landing.md` reads the table.
//!
//! `cargo run --release -p studies --bin touchdown_envelope`

use cat_env::flight::{Flight, FlightConfig};
use cat_env::landing::{Landing, LandingConfig};
use cat_env::{Release, RobotModel};
use nalgebra::{UnitQuaternion, Vector3};
use rayon::prelude::*;

/// Seconds before touch-down at which the servos start.
const LEAD_S: f64 = 0.1;

fn release(axis: &str, tilt_deg: f64) -> Release {
    let axis = match axis {
        "roll" => Vector3::x_axis(),
        _ => Vector3::y_axis(),
    };
    Release {
        attitude: UnitQuaternion::from_axis_angle(&axis, tilt_deg.to_radians()),
        shape_rad: [0.0; 5],
        ..Release::paper()
    }
}

/// Fly `release` to touch-down, the servos at `rates` from `LEAD_S` before it
/// (`None`: never commanded at all).
fn touch_down(release: &Release, rates: Option<[f64; 5]>) -> Flight {
    let model = RobotModel::paper();
    let fly = |f: &mut Flight| {
        while f.touchdown().is_none() {
            f.advance(0.01);
        }
    };
    let mut f = Flight::new(&model, release, FlightConfig::default()).unwrap();
    if let Some(rates) = rates {
        let mut still = f.clone();
        fly(&mut still);
        f.advance(still.touchdown().unwrap().time_s - LEAD_S);
        f.set_servo_rates(&rates).unwrap();
    }
    fly(&mut f);
    f
}

fn land(f: &Flight, stall_torque_nm: f64) -> String {
    land_with(
        f,
        LandingConfig {
            stall_torque_nm,
            ..LandingConfig::default()
        },
    )
}

fn land_with(f: &Flight, cfg: LandingConfig) -> String {
    let cfg = LandingConfig {
        duration_s: 1.0,
        ..cfg
    };
    let r = Landing::start(f, cfg).unwrap().finish().unwrap();
    let worse = r.rest_tilt_front_deg.max(r.rest_tilt_back_deg);
    let outcome = match (r.on_feet, r.at_rest) {
        (true, _) => "**on feet**",
        (false, false) => "still moving",
        // Upright enough but resting on a torso half.
        (false, true) if worse <= cfg.rest_tilt_deg => "on a torso",
        (false, true) => "fallen",
    };
    format!(
        "{outcome} ({:.0}° / {:.0}°)",
        r.rest_tilt_front_deg, r.rest_tilt_back_deg
    )
}

fn main() {
    let mut rows = Vec::new();
    for axis in ["roll", "pitch"] {
        for (motion, rate) in [
            ("still", 0.0),
            ("twist", 0.5),
            ("twist", 2.0),
            ("legs", 0.5),
            ("legs", 2.0),
        ] {
            for tilt in [0.0, 0.1, 0.5, 2.0, 5.0] {
                rows.push((axis, motion, rate, tilt));
            }
        }
    }
    let out: Vec<String> = rows
        .par_iter()
        .map(|&(axis, motion, rate, tilt)| {
            let rates = match motion {
                "twist" => [0.0, 0.0, rate, 0.0, -rate],
                _ => [rate, rate, 0.0, 0.0, 0.0],
            };
            let f = touch_down(&release(axis, tilt), (motion != "still").then_some(rates));
            let [tf, tb] = f.tilts_deg();
            format!(
                "| {axis} | {motion} | {rate} | {tilt} | {tf:.2} / {tb:.2} | {:.4} | {} | {} |",
                f.kinetic_energy(),
                land(&f, 1.0),
                land(&f, 2.0)
            )
        })
        .collect();
    println!("| axis | motion | rate, rad/s | release tilt, ° | touch-down tilts F / B, ° | internal KE at touch-down, J | 1 N m: outcome (rest tilts) | 2 N m |");
    println!("|---|---|---|---|---|---|---|---|");
    for row in out {
        println!("{row}");
    }
    println!("\nThe same still, upright drop twice:\n");
    println!("| servos | touch-down time, s | 1 N m | 2 N m |");
    println!("|---|---|---|---|");
    for (name, rates) in [
        ("never commanded", None),
        ("stopped again 0.1 s before", Some([0.0; 5])),
    ] {
        let f = touch_down(&release("roll", 0.0), rates);
        println!(
            "| {name} | {:.16} | {} | {} |",
            f.touchdown().unwrap().time_s,
            land(&f, 1.0),
            land(&f, 2.0)
        );
    }
    println!("\nThe still robot at 0.5° of roll, 2 N m, against the rapier and servo settings:\n");
    println!("| setting | outcome (rest tilts) |");
    println!("|---|---|");
    let f = touch_down(&release("roll", 0.5), None);
    let base = LandingConfig {
        stall_torque_nm: 2.0,
        ..LandingConfig::default()
    };
    let settings = [
        ("the default (16 substeps, 4 iterations)", base),
        (
            "64 substeps",
            LandingConfig {
                substeps: 64,
                ..base
            },
        ),
        (
            "32 solver iterations",
            LandingConfig {
                solver_iterations: 32,
                ..base
            },
        ),
        (
            "servo damping 3 N m s/rad (10×)",
            LandingConfig {
                damping_nms_per_rad: 3.0,
                ..base
            },
        ),
        (
            "servo stiffness 5 N m/rad (¼)",
            LandingConfig {
                stiffness_nm_per_rad: 5.0,
                ..base
            },
        ),
        (
            "servo stiffness 60 N m/rad (3×)",
            LandingConfig {
                stiffness_nm_per_rad: 60.0,
                ..base
            },
        ),
        (
            "friction 0.6",
            LandingConfig {
                friction: 0.6,
                ..base
            },
        ),
        (
            "friction 1.0",
            LandingConfig {
                friction: 1.0,
                ..base
            },
        ),
    ];
    let out: Vec<String> = settings
        .par_iter()
        .map(|(name, cfg)| format!("| {name} | {} |", land_with(&f, *cfg)))
        .collect();
    for row in out {
        println!("{row}");
    }
}

//! The landing gear's design study: for a still, belly-down, legs-out drop,
//! the largest roll and the largest pitch at touch-down that still end on the
//! feet, 1.0 s after touch-down with the servos holding, against the gear's
//! footprint, travel, spring and damping, the servos' stall torque, the drop
//! height, and rapier's own settings (substeps, friction).
//!
//! `cargo run --release -p studies --bin landing_gear -- [TABLE]`, TABLE one
//! of `footprint`, `spring`, `torque`, `height`, `tall`, `contact`, `stiff`, `waist`, `probe`
//! (all of them without one). Each row reports the tolerance (every tilt up
//! to it stands, in 1° steps), and at 3° of roll the peak ground force, the
//! largest stroke and whether the robot bounced.

use cat_env::flight::{Flight, FlightConfig};
use cat_env::landing::{Landing, LandingConfig, LandingReport};
use cat_env::{LandingGear, Release, RobotModel};
use nalgebra::{UnitQuaternion, Vector3};
use rayon::prelude::*;

/// Tilts tried, degrees: every whole degree up to the first fall.
const TILTS_DEG: [f64; 16] = [
    0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0, 11.0, 12.0, 13.0, 14.0, 15.0,
];

/// A case of the study: the robot, the landing settings and the drop.
#[derive(Clone, Copy)]
struct Case {
    model: RobotModel,
    landing: LandingConfig,
    /// Height of the centre of mass at release, m.
    height_m: f64,
}

/// A still drop landed for 1.0 s.
fn drop(
    case: &Case,
    axis: &str,
    tilt_deg: f64,
) -> (
    Flight,
    Result<LandingReport, cat_env::landing::LandingError>,
) {
    let axis = match axis {
        "roll" => Vector3::x_axis(),
        _ => Vector3::y_axis(),
    };
    let release = Release {
        attitude: UnitQuaternion::from_axis_angle(&axis, tilt_deg.to_radians()),
        shape_rad: [0.0; 5],
        com_height_m: case.height_m,
        ..Release::paper()
    };
    let mut f = Flight::new(&case.model, &release, FlightConfig::default()).unwrap();
    while f.touchdown().is_none() {
        f.advance(0.01);
    }
    let cfg = LandingConfig {
        duration_s: 1.0,
        ..case.landing
    };
    let r = Landing::start(&f, cfg).unwrap().finish();
    (f, r)
}

/// The largest tilt about `axis` up to which every tilt tried stands, and
/// how many of the tilts tried stand (the edge is chaotic: some larger
/// tilts stand where a smaller one falls). A landing that diverges counts
/// as a fall, and the count of them is given.
fn tolerance(case: &Case, axis: &str) -> String {
    let landed: Vec<Option<bool>> = TILTS_DEG
        .par_iter()
        .map(|&t| {
            drop(case, axis, t)
                .1
                .ok()
                .filter(|r| r.diverged_at_s.is_none())
                .map(|r| r.on_feet)
        })
        .collect();
    let stands: Vec<bool> = landed.iter().map(|s| *s == Some(true)).collect();
    let n = stands.iter().filter(|&&s| s).count();
    let diverged = landed.iter().filter(|s| s.is_none()).count();
    let diverged = if diverged > 0 {
        format!(", {diverged} diverged")
    } else {
        String::new()
    };
    let edge = match stands.iter().position(|s| !s) {
        Some(0) => "falls at 0°".into(),
        Some(k) => format!("{:.0}°", TILTS_DEG[k - 1]),
        None => format!("≥ {:.0}°", TILTS_DEG[TILTS_DEG.len() - 1]),
    };
    format!("{edge} ({n}/{}{diverged})", TILTS_DEG.len())
}

fn row(name: &str, case: &Case) -> String {
    let at_3 = match drop(case, "roll", 3.0).1 {
        Ok(r) if r.diverged_at_s.is_none() => format!(
            "{:.2} | {:.1} | {}",
            r.peak_force_n / 1000.0,
            r.peak_stroke_m * 100.0,
            if r.bounced { "yes" } else { "no" }
        ),
        _ => "diverged | | ".into(),
    };
    format!(
        "| {name} | {} | {} | {at_3} |",
        tolerance(case, "roll"),
        tolerance(case, "pitch"),
    )
}

fn header() {
    println!("| case | roll tolerance (tilts 0–15° that stand) | pitch tolerance | peak force at 3° roll, kN | stroke, cm | bounced |");
    println!("|---|---|---|---|---|---|");
}

fn geared(edit: impl Fn(&mut LandingGear)) -> RobotModel {
    let mut g = LandingGear::default_design();
    edit(&mut g);
    RobotModel {
        gear: Some(g),
        ..RobotModel::paper()
    }
}

fn base(model: RobotModel, torque: f64) -> Case {
    Case {
        model,
        landing: LandingConfig {
            stall_torque_nm: torque,
            ..LandingConfig::default()
        },
        height_m: 2.0,
    }
}

fn main() {
    let which = std::env::args().nth(1);
    let want = |t: &str| which.as_deref().is_none_or(|w| w == t);
    if which.as_deref() == Some("toml") {
        print!("{}", RobotModel::with_gear().to_toml_string());
        return;
    }
    if want("probe") {
        let case = base(RobotModel::with_gear(), 2.0);
        for t in [0.0, 2.0, 5.0, 8.0] {
            let (f, r) = drop(&case, "roll", t);
            let r = r.unwrap();
            println!(
                "roll {t}: td {:?} on_feet {} tilts {:.1}/{:.1} force {:.0} N stroke {:.3} bounced {} rest {:?}",
                f.touchdown().unwrap().body_name(),
                r.on_feet,
                r.rest_tilt_front_deg,
                r.rest_tilt_back_deg,
                r.peak_force_n,
                r.peak_stroke_m,
                r.bounced,
                r.resting_on
            );
        }
    }
    if want("footprint") {
        println!("\nFootprint and travel (3000 N/m, 300 N s/m, 20 N preload, 2 N m):\n");
        header();
        println!(
            "{}",
            row("rigid legs (no gear)", &base(RobotModel::paper(), 2.0))
        );
        for offset in [0.025, 0.04, 0.06, 0.08] {
            for travel in [0.02, 0.03, 0.04, 0.05] {
                let m = geared(|g| {
                    g.foot_offset_m = offset;
                    g.travel_m = travel;
                });
                let name = format!("±{:.1} cm, {:.0} cm travel", offset * 100.0, travel * 100.0);
                println!("{}", row(&name, &base(m, 2.0)));
            }
        }
    }
    if want("spring") {
        println!("\nSpring rate and damping (±8 cm, 5 cm travel, 20 N preload, 2 N m):\n");
        header();
        for k in [4000.0, 8000.0, 16000.0, 32000.0] {
            for c in [100.0, 300.0] {
                let m = geared(|g| {
                    g.spring_n_per_m = k;
                    g.damping_ns_per_m = c;
                });
                println!("{}", row(&format!("{k} N/m, {c} N s/m"), &base(m, 2.0)));
            }
        }
    }
    if want("torque") {
        println!("\nStall torque, the default gear (±8 cm, 5 cm) beside the rigid legs:\n");
        header();
        for torque in [1.0, 2.0] {
            let name = format!("gear, {torque} N m");
            println!("{}", row(&name, &base(RobotModel::with_gear(), torque)));
            let name = format!("rigid legs, {torque} N m");
            println!("{}", row(&name, &base(RobotModel::paper(), torque)));
        }
    }
    if want("height") {
        println!("\nDrop height (centre of mass at release), the default gear, 2 N m:\n");
        header();
        for h in [1.2, 3.0] {
            let case = Case {
                height_m: h,
                ..base(RobotModel::with_gear(), 2.0)
            };
            println!("{}", row(&format!("{h} m"), &case));
        }
    }
    if want("tall") {
        println!("\nTravel, from 2 m and 3 m, on both grounds (3000 N/m, 300 N s/m, 2 N m):\n");
        header();
        for hz in [30.0, 300.0] {
            for h in [2.0, 3.0] {
                for travel_cm in [5.0, 6.0, 7.0, 8.0, 10.0] {
                    let mut case = Case {
                        height_m: h,
                        ..base(geared(|g| g.travel_m = travel_cm / 100.0), 2.0)
                    };
                    case.landing.contact_hz = hz;
                    let name = format!("{hz} Hz, {h} m: {travel_cm} cm");
                    println!("{}", row(&name, &case));
                }
            }
        }
        println!("\nThe 3 m drop on 5 cm of travel: spring and damping (2 N m):\n");
        header();
        for hz in [30.0, 300.0] {
            for (k, c) in [(3000.0, 200.0), (6000.0, 300.0), (1500.0, 300.0)] {
                let mut case = Case {
                    height_m: 3.0,
                    ..base(
                        geared(|g| {
                            g.spring_n_per_m = k;
                            g.damping_ns_per_m = c;
                        }),
                        2.0,
                    )
                };
                case.landing.contact_hz = hz;
                println!("{}", row(&format!("{hz} Hz: {k} N/m, {c} N s/m"), &case));
            }
        }
    }
    if want("contact") {
        println!("\nrapier's own settings, the default gear and the rigid legs, 2 N m:\n");
        header();
        for (name, model) in [
            ("gear", RobotModel::with_gear()),
            ("rigid", RobotModel::paper()),
        ] {
            let mut settings = Vec::new();
            for hz in [30.0, 100.0, 300.0, 1000.0] {
                settings.push((format!("{name}: contact {hz} Hz"), hz, 16, 0.8));
            }
            for sub in [32, 64] {
                settings.push((format!("{name}: {sub} substeps"), 30.0, sub, 0.8));
            }
            for mu in [0.6, 1.0] {
                settings.push((format!("{name}: friction {mu}"), 30.0, 16, mu));
            }
            for (label, hz, sub, mu) in settings {
                let mut case = base(model, 2.0);
                case.landing.contact_hz = hz;
                case.landing.substeps = sub;
                case.landing.friction = mu;
                println!("{}", row(&label, &case));
            }
        }
    }
    if want("waist") {
        println!(
            "\nA flexible waist: the bend servo's position gain (the others' 20 N m/rad), 2 N m:\n"
        );
        header();
        for (name, model) in [
            ("gear", RobotModel::with_gear()),
            ("rigid", RobotModel::paper()),
        ] {
            for hz in [30.0, 300.0] {
                for kw in [20.0, 5.0, 2.0, 0.5] {
                    let mut case = base(model, 2.0);
                    case.landing.contact_hz = hz;
                    case.landing.waist_stiffness_nm_per_rad = Some(kw);
                    println!(
                        "{}",
                        row(&format!("{name}, {hz} Hz: waist {kw} N m/rad"), &case)
                    );
                }
            }
        }
    }
    if want("stiff") {
        println!(
            "\nSpring and damping on stiffer contacts (±8 cm, 5 cm travel, 20 N preload, 2 N m):\n"
        );
        header();
        for hz in [30.0, 100.0, 300.0] {
            for k in [2000.0, 3000.0, 4000.0, 8000.0, 16000.0] {
                for c in [200.0, 300.0, 400.0] {
                    let m = geared(|g| {
                        g.spring_n_per_m = k;
                        g.damping_ns_per_m = c;
                    });
                    let mut case = base(m, 2.0);
                    case.landing.contact_hz = hz;
                    println!("{}", row(&format!("{hz} Hz: {k} N/m, {c} N s/m"), &case));
                }
            }
        }
    }
}

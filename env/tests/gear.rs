//! The landing gear: its mass in the flight's conservation laws, its feet at
//! touch-down, the hand-over to rapier with the feet on their stops, and
//! what the springs do to the impact.

use cat_env::dynamics::{ShapeFrame, ShapeMotion};
use cat_env::nalgebra::{UnitQuaternion, Vector3};
use cat_env::{Flight, FlightConfig, Landing, LandingConfig, Release, RobotModel};
use cat_env::{RapierRobot, RapierRobotConfig};

/// A spinning, shape-changing flight of the geared robot, stopped mid-air.
fn spinning_flight(model: &RobotModel) -> Flight {
    let release = Release {
        attitude: UnitQuaternion::from_euler_angles(0.4, -0.3, 1.1),
        spin_rad_s: Vector3::new(1.5, -2.0, 0.7),
        shape_rad: [0.3, 0.9, 0.4, 1.2, -0.8],
        ..Release::paper()
    };
    let cfg = FlightConfig {
        ground: false,
        ..FlightConfig::default()
    };
    let mut f = Flight::new(model, &release, cfg).unwrap();
    f.set_servo_rates(&[6.0, -5.0, 8.0, -4.0, 7.0]).unwrap();
    f.advance(0.05);
    f.set_servo_rates(&[-7.0, 6.0, -3.0, 5.0, -8.0]).unwrap();
    f.advance(0.05);
    f
}

#[test]
fn the_geared_flight_keeps_its_momentum_and_balances_its_work() {
    let model = RobotModel::with_gear();
    let f = spinning_flight(&model);
    let l0 = f.initial_angular_momentum();
    let l1 = f.angular_momentum_world();
    assert!(l0.norm() > 0.01, "{l0}");
    assert!((l1 - l0).norm() <= 1e-9 * l0.norm(), "{l0} -> {l1}");
    // Work-energy: the servos' signed work is the change of kinetic energy.
    let dke = f.kinetic_energy() - f.initial_kinetic_energy();
    let w = f.energy().signed_total_j();
    assert!((w - dke).abs() <= 1e-5 * dke.abs().max(1.0), "{w} vs {dke}");
}

#[test]
fn the_gear_changes_the_flight_and_no_gear_is_the_contracts_robot() {
    // The gear's mass is in the flight: the same commands give another flip.
    let f0 = spinning_flight(&RobotModel::paper());
    let f1 = spinning_flight(&RobotModel::with_gear());
    let (a, b) = (f0.attitude(), f1.attitude());
    assert!(a.angle_to(&b) > 1e-4, "{}", a.angle_to(&b));
    // An absent gear is the contract's legs, to the bit.
    let mut m = RobotModel::paper();
    m.gear = None;
    assert_eq!(m.total_mass_kg(), 5.0);
}

#[test]
fn the_feet_touch_down_first_and_exactly_at_the_ground() {
    let model = RobotModel::with_gear();
    let g = model.gear.unwrap();
    // Belly down, legs out, straight waist: the feet are the lowest points.
    let release = Release {
        attitude: UnitQuaternion::identity(),
        shape_rad: [0.0; 5],
        ..Release::paper()
    };
    let mut f = Flight::new(&model, &release, FlightConfig::default()).unwrap();
    while f.touchdown().is_none() {
        f.advance(0.01);
    }
    let td = f.touchdown().unwrap();
    assert!(td.body_name().ends_with("legs"), "{}", td.body_name());
    // The foot's bottom, from the waist: the pivot, the legs and the
    // travel along −z, and the ball's radius.
    let mp = f.mass_properties();
    let frame = ShapeFrame::new(mp, &ShapeMotion::default());
    let bottom = frame.pivots[0].z - g.foot_reach_m(mp.leg_length) - g.foot_radius_m;
    let com_above_bottom = frame.com.z - bottom;
    let com_z = f.com_position_at(td.time_s).z;
    assert!(
        (com_z - com_above_bottom).abs() < 1e-9,
        "{com_z} vs {com_above_bottom}"
    );
}

#[test]
fn the_hand_over_puts_the_feet_on_their_stops_with_the_flights_momentum() {
    let model = RobotModel::with_gear();
    let f = spinning_flight(&model);
    let robot = RapierRobot::from_flight(&f, RapierRobotConfig::default()).unwrap();
    for u in robot.foot_compression_m() {
        assert!(u.abs() < 1e-12, "{u}");
    }
    for v in robot.foot_rates_m_s() {
        assert!(v.abs() < 1e-12, "{v}");
    }
    let m = model.total_mass_kg();
    assert!((robot.total_mass_kg() - m - 2.0 * 1e-7).abs() < 1e-12);
    let p_exact = m * f.com_velocity_at(f.time_s());
    let p = robot.linear_momentum();
    assert!(
        (p - p_exact).norm() <= 1e-6 * p_exact.norm().max(1.0),
        "{p} vs {p_exact}"
    );
    let l_exact = f.angular_momentum_world();
    let l = robot.angular_momentum();
    assert!(
        (l - l_exact).norm() <= 1e-6 * l_exact.norm(),
        "{l} vs {l_exact}"
    );
    let ke = robot.internal_kinetic_energy();
    let ke_exact = f.kinetic_energy();
    assert!(
        (ke - ke_exact).abs() <= 1e-6 * ke_exact,
        "{ke} vs {ke_exact}"
    );
}

fn still_drop(model: &RobotModel) -> cat_env::LandingReport {
    let release = Release {
        attitude: UnitQuaternion::identity(),
        shape_rad: [0.0; 5],
        ..Release::paper()
    };
    let mut f = Flight::new(model, &release, FlightConfig::default()).unwrap();
    while f.touchdown().is_none() {
        f.advance(0.01);
    }
    let cfg = LandingConfig {
        duration_s: 1.0,
        stall_torque_nm: 2.0,
        ..LandingConfig::default()
    };
    Landing::start(&f, cfg).unwrap().finish().unwrap()
}

#[test]
fn the_feet_give_at_touch_down_and_the_peak_force_drops() {
    let rigid = still_drop(&RobotModel::paper());
    let geared = still_drop(&RobotModel::with_gear());
    assert_eq!(rigid.peak_stroke_m, 0.0);
    let travel = RobotModel::with_gear().gear.unwrap().travel_m;
    assert!(
        geared.peak_stroke_m > 1e-3 && geared.peak_stroke_m <= travel + 1e-3,
        "{}",
        geared.peak_stroke_m
    );
    assert!(
        geared.peak_force_n < 0.75 * rigid.peak_force_n,
        "{} vs {}",
        geared.peak_force_n,
        rigid.peak_force_n
    );
    assert!(geared.on_feet, "{geared:?}");
}

#[test]
fn the_mjcf_carries_the_gear_and_the_urdf_refuses_its_springs() {
    use cat_env::description::{mjcf, urdf, DescriptionConfig};
    let cfg = DescriptionConfig::default();
    let model = RobotModel::with_gear();
    let g = model.gear.unwrap();
    let xml = mjcf(&model, &cfg, "test").unwrap();
    // Four feet, each a slide joint with the gear's travel, spring and damper.
    assert_eq!(xml.matches(r#"type="slide""#).count(), 4);
    assert_eq!(xml.matches(r#"type="sphere""#).count(), 4);
    assert_eq!(xml.matches(r#"type="capsule""#).count(), 2);
    let joint = format!(
        r#"range="0 {:?}" stiffness="{:?}" springref="{:?}" damping="{:?}""#,
        g.travel_m,
        g.spring_n_per_m,
        -g.preload_n / g.spring_n_per_m,
        g.damping_ns_per_m
    );
    assert_eq!(xml.matches(&joint).count(), 4, "{xml}");
    // The robot without a gear has none of it.
    let bare = mjcf(&RobotModel::paper(), &cfg, "test").unwrap();
    assert!(!bare.contains("slide") && !bare.contains("crossbar"));
    let err = urdf(&model, &cfg, "test").unwrap_err().to_string();
    assert!(
        err.contains("[gear]") && err.contains("gear.spring_n_per_m"),
        "{err}"
    );
}

/// A still drop of the default gear at `roll_deg`, landed with `edit`.
fn rolled_drop(roll_deg: f64, edit: impl Fn(&mut LandingConfig)) -> bool {
    let release = Release {
        attitude: UnitQuaternion::from_axis_angle(&Vector3::x_axis(), roll_deg.to_radians()),
        shape_rad: [0.0; 5],
        ..Release::paper()
    };
    let mut f = Flight::new(&RobotModel::with_gear(), &release, FlightConfig::default()).unwrap();
    while f.touchdown().is_none() {
        f.advance(0.01);
    }
    let mut cfg = LandingConfig {
        duration_s: 1.0,
        stall_torque_nm: 2.0,
        ..LandingConfig::default()
    };
    edit(&mut cfg);
    Landing::start(&f, cfg).unwrap().finish().unwrap().on_feet
}

#[test]
fn the_gears_standing_holds_across_substeps_and_friction() {
    // At 0–2° of roll; at friction 1.0 the edge is 2° (docs/landing-gear.md).
    for roll in [0.0, 1.0, 2.0] {
        for substeps in [16, 32, 64] {
            assert!(
                rolled_drop(roll, |c| c.substeps = substeps),
                "{roll}° at {substeps} substeps"
            );
        }
        for friction in [0.6, 1.0] {
            assert!(
                rolled_drop(roll, |c| c.friction = friction),
                "{roll}° at friction {friction}"
            );
        }
    }
}

#[test]
fn a_waist_as_stiff_as_the_servos_is_no_waist_and_a_bad_one_is_refused_by_name() {
    let release = Release {
        attitude: UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 3f64.to_radians()),
        shape_rad: [0.0; 5],
        ..Release::paper()
    };
    let mut f = Flight::new(&RobotModel::with_gear(), &release, FlightConfig::default()).unwrap();
    while f.touchdown().is_none() {
        f.advance(0.01);
    }
    let land = |waist: Option<f64>| {
        let cfg = LandingConfig {
            duration_s: 0.2,
            waist_stiffness_nm_per_rad: waist,
            ..LandingConfig::default()
        };
        Landing::start(&f, cfg).map(|mut l| l.finish())
    };
    let same = land(Some(LandingConfig::default().stiffness_nm_per_rad));
    assert_eq!(same.unwrap().unwrap(), land(None).unwrap().unwrap());
    // A softer waist is another landing.
    assert_ne!(
        land(Some(0.5)).unwrap().unwrap(),
        land(None).unwrap().unwrap()
    );
    for bad in [-1.0, f64::NAN] {
        let err = land(Some(bad)).unwrap_err().to_string();
        assert!(err.contains("waist_stiffness_nm_per_rad"), "{err}");
    }
}

#[test]
fn a_landing_that_blows_up_ends_there_as_a_fall() {
    // A 1e5 Hz contact solved in one 20 ms substep: rapier cannot hold it.
    let release = Release {
        attitude: UnitQuaternion::identity(),
        shape_rad: [0.0; 5],
        ..Release::paper()
    };
    let mut f = Flight::new(&RobotModel::with_gear(), &release, FlightConfig::default()).unwrap();
    while f.touchdown().is_none() {
        f.advance(0.01);
    }
    let cfg = LandingConfig {
        duration_s: 1.0,
        substeps: 1,
        contact_hz: 1e5,
        ..LandingConfig::default()
    };
    let mut landing = Landing::start(&f, cfg).unwrap();
    let r = landing.finish().unwrap();
    let at = r.diverged_at_s.expect("this landing blows up");
    assert!(at > 0.0 && at < 1.0, "{at}");
    assert!(!r.on_feet && !r.at_rest, "{r:?}");
    assert!(landing.is_over());
    // It stops where it blew up: no more steps.
    assert!(landing.advance(0.5).unwrap());
    assert_eq!(landing.report().duration_s, r.duration_s);
    // The well-posed landing of the same drop does not.
    let fine = Landing::start(&f, LandingConfig::default())
        .unwrap()
        .finish()
        .unwrap();
    assert_eq!(fine.diverged_at_s, None);
}

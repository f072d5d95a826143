//! rapier3d: the multibody against the exact model, the hand-over at
//! touch-down, and landings that run to rest.

use cat_env::dynamics::BODY_NAMES;
use cat_env::nalgebra::{UnitQuaternion, Vector3};
use cat_env::table::fly_table;
use cat_env::{Flight, FlightConfig, Release, RobotModel};
use cat_env::{Landing, LandingConfig, LandingServos, RapierRobot, RapierRobotConfig};
use cat_policies::paper::PaperSchedule;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A flight with random joint angles and rates, spin, and attitude, stopped mid-air.
fn random_flight(rng: &mut ChaCha8Rng) -> Flight {
    let model = RobotModel::paper();
    let mut release = Release::paper();
    release.attitude = UnitQuaternion::from_euler_angles(
        rng.random_range(-3.0..3.0),
        rng.random_range(-1.5..1.5),
        rng.random_range(-3.0..3.0),
    );
    release.spin_rad_s = Vector3::from_fn(|_, _| rng.random_range(-3.0..3.0));
    release.shape_rad = [
        rng.random_range(0.1..1.4),
        rng.random_range(0.1..1.4),
        rng.random_range(-3.0..3.0),
        rng.random_range(0.1..2.5),
        rng.random_range(-3.0..3.0),
    ];
    let cfg = FlightConfig {
        ground: false,
        ..FlightConfig::default()
    };
    let mut f = Flight::new(&model, &release, cfg).unwrap();
    let rates: [f64; 5] = std::array::from_fn(|_| rng.random_range(-10.0..10.0));
    f.set_servo_rates(&rates).unwrap();
    f.advance(0.03);
    f
}

#[test]
fn rapier_kinematics_and_velocities_equal_the_exact_model() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    for _ in 0..20 {
        let f = random_flight(&mut rng);
        let r = RapierRobot::from_flight(&f, RapierRobotConfig::default()).unwrap();
        for (i, name) in BODY_NAMES.iter().enumerate() {
            let dr = (r.body_rotation(i) - f.body_rotation(i)).abs().max();
            let dp = (r.body_position(i) - f.body_position(i)).norm();
            let (v, w) = r.body_velocity(i);
            let dv = (v - f.body_velocity_world(i)).norm();
            let dw = (w - f.body_angular_velocity_world(i)).norm();
            assert!(
                dr < 1e-12 && dp < 1e-12 && dv < 1e-11 && dw < 1e-11,
                "{name}: rotation {dr:e}, position {dp:e}, velocity {dv:e}, angular {dw:e}"
            );
        }
        let dq: f64 = (0..5)
            .map(|j| (r.joint_angles()[j] - f.joint_angles()[j]).abs())
            .fold(0.0, f64::max);
        let dqd: f64 = (0..5)
            .map(|j| (r.joint_rates()[j] - f.joint_rates()[j]).abs())
            .fold(0.0, f64::max);
        assert!(dq < 1e-12 && dqd < 1e-12, "joints {dq:e}, rates {dqd:e}");
    }
}

/// The paper's schedule flown to touch-down by the exact solver.
fn touched_down(table: &cat_env::table::ServoTable) -> Flight {
    let (_, flight) = fly_table(
        &RobotModel::paper(),
        &Release::paper(),
        table,
        cat_env::table::Ending::DROP,
        cat_env::flight::DEFAULT_MAX_STEP_S,
    )
    .unwrap();
    assert!(flight.touchdown().is_some());
    flight
}

fn tuned_schedule() -> cat_env::table::ServoTable {
    // A schedule of the paper's family that tumbles on landing: the one
    // `policies tune-paper --tilt 5` found (its parameters, written here so
    // that the test does not read a committed result).
    PaperSchedule {
        swing_angle_rad: std::f64::consts::FRAC_PI_2,
        leg_rate_rad_s: 9.432930246695555,
        twist_rate_rad_s: 14.399583491496617,
        turn_time_s: 0.5507231120799213,
        unbend_start_s: 0.5507236860338145,
        unbend_rate_rad_s: 15.0,
        unbend_duration_s: 0.06981317007977318,
        leg_gear_ratio: 0.607,
    }
    .to_table()
    .unwrap()
}

#[test]
fn hand_over_keeps_momentum_and_kinetic_energy() {
    let flight = touched_down(&PaperSchedule::baseline().to_table().unwrap());
    let robot = RapierRobot::from_flight(&flight, RapierRobotConfig::default()).unwrap();
    let m = RobotModel::paper().total_mass_kg();
    let p_exact = m * flight.com_velocity_at(flight.time_s());
    let p = robot.linear_momentum();
    assert!(
        (p - p_exact).norm() <= 1e-6 * p_exact.norm(),
        "{p} vs {p_exact}"
    );
    // L about the centre of mass is zero in the flight: compare with the size of
    // the bodies' own momenta.
    let scale: f64 = (0..4)
        .map(|i| {
            let (v, _) = robot.body_velocity(i);
            robot.body_mass(i) * 0.1 * (v - p / m).norm()
        })
        .sum();
    let l = robot.angular_momentum();
    assert!(
        l.norm() <= 1e-6 * scale,
        "|L| = {:e}, scale {scale:e}",
        l.norm()
    );
    let ke_exact = flight.kinetic_energy() + 0.5 * p_exact.norm_squared() / m;
    let ke = robot.kinetic_energy();
    assert!(
        (ke - ke_exact).abs() <= 1e-6 * ke_exact,
        "{ke} vs {ke_exact}"
    );
    let ke_int = robot.internal_kinetic_energy();
    assert!(
        (ke_int - flight.kinetic_energy()).abs() <= 1e-6 * flight.kinetic_energy(),
        "internal {ke_int} vs {}",
        flight.kinetic_energy()
    );
}

#[test]
fn rapier_default_damping_is_removed_and_momentum_is_kept_in_free_fall() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let f = random_flight(&mut rng);
    let mut robot = RapierRobot::from_flight(&f, RapierRobotConfig::default()).unwrap();
    assert!(
        robot.damping().iter().all(|&d| d == 0.0),
        "{}",
        robot.damping()
    );
    // Joints free, spinning and shape-changing bodies: only the integrator moves
    // L. (Short enough that no joint reaches a limit, where KE is lost.)
    let l0 = robot.angular_momentum();
    let ke0 = robot.internal_kinetic_energy();
    for _ in 0..10 {
        robot.step();
    }
    let l1 = robot.angular_momentum();
    assert!(
        (l1 - l0).norm() <= 2e-3 * l0.norm(),
        "L {l0} -> {l1} after 10 steps"
    );
    let ke1 = robot.internal_kinetic_energy();
    assert!((ke1 - ke0).abs() <= 2e-3 * ke0, "KE {ke0} -> {ke1}");
}

#[test]
fn rapier_flies_the_paper_schedule_to_the_exact_flip_within_0_2_degrees() {
    let model = RobotModel::paper();
    let release = Release::paper();
    let table = PaperSchedule::baseline().to_table().unwrap();
    let t_end = 0.65;
    let ending = cat_env::table::Ending::FreeFall { time_s: t_end };
    let (exact, _) = fly_table(&model, &release, &table, ending, 1e-4).unwrap();
    let flip_at = |dt: f64, iterations: usize| {
        let cfg = RapierRobotConfig {
            dt_s: dt,
            solver_iterations: iterations,
            ..RapierRobotConfig::default()
        };
        cat_env::rapier_robot::rapier_flip(&model, &release, &table, t_end, cfg, |_| {}).unwrap()
    };
    let fine = flip_at(1e-4, 4);
    assert!(
        (fine - exact.flip_deg).abs() < 0.2,
        "rapier {fine:.3}° vs exact {:.3}°",
        exact.flip_deg
    );
    // First order: halving the step halves the error.
    let coarse = flip_at(2e-4, 4);
    let ratio = (coarse - exact.flip_deg) / (fine - exact.flip_deg);
    assert!((1.6..2.4).contains(&ratio), "error ratio {ratio}");
    // One solver iteration tracks the motors worse.
    let one = flip_at(1e-4, 1);
    assert!((one - exact.flip_deg).abs() > 2.0 * (fine - exact.flip_deg).abs());
}

#[test]
fn servo_work_after_touch_down_balances_kinetic_energy_in_free_fall() {
    // No ground and no joint limit in reach: the only work on the robot's
    // internal motion is the servos'. Servos follow a fast swing of every joint.
    let model = RobotModel::paper();
    let mut release = Release::paper();
    release.shape_rad = [0.8, 0.8, 1.0, 1.5, -1.0];
    release.spin_rad_s = Vector3::new(0.5, -1.0, 2.0);
    let cfg = FlightConfig {
        ground: false,
        ..FlightConfig::default()
    };
    let mut f = Flight::new(&model, &release, cfg).unwrap();
    f.set_servo_rates(&[3.0, -3.0, 10.0, 4.0, -8.0]).unwrap();
    f.advance(0.02);
    let mut landing = Landing::start_in_air(
        &f,
        LandingConfig {
            servos: LandingServos::Follow,
            duration_s: 0.3,
            ..LandingConfig::default()
        },
    )
    .unwrap();
    let ke0 = landing.robot().internal_kinetic_energy();
    for k in 0..15 {
        let s = if k % 2 == 0 { 1.0 } else { -1.0 };
        landing.set_servo_rates(&[4.0 * s, -4.0 * s, 12.0 * s, -6.0 * s, 10.0 * s]);
        landing.advance(0.02).unwrap();
    }
    let dke = landing.robot().internal_kinetic_energy() - ke0;
    let w = landing.signed_work_j();
    assert!(
        landing.work_j() > 0.5,
        "too little work to test: {}",
        landing.work_j()
    );
    assert!(
        (w - dke).abs() <= 0.02 * landing.work_j(),
        "signed servo work {w:.4} J, ΔKE {dke:.4} J (|work| {:.4} J)",
        landing.work_j()
    );
}

fn land(table: &cat_env::table::ServoTable, cfg: LandingConfig) -> cat_env::landing::LandingReport {
    let flight = touched_down(table);
    let mut landing = Landing::start(&flight, cfg).unwrap();
    landing.finish().unwrap()
}

#[test]
fn landings_of_the_paper_and_tuned_schedules_run_to_rest() {
    for table in [
        PaperSchedule::baseline().to_table().unwrap(),
        tuned_schedule(),
    ] {
        let cfg = LandingConfig {
            duration_s: 1.5,
            ..LandingConfig::default()
        };
        let r = land(&table, cfg);
        assert!(r.at_rest, "{r:?}");
        assert!(r.kinetic_energy_end_j < 1e-2, "{r:?}");
        assert!(
            r.peak_force_n.is_finite() && r.peak_force_n > 100.0,
            "{r:?}"
        );
        assert!(r.energy_after_touchdown_j.is_finite(), "{r:?}");
        assert_eq!(r.first_contact, "fore_legs");
    }
}

#[test]
fn an_upright_drop_with_legs_extended_stands_on_its_feet() {
    // Belly down, legs out, waist straight, from 0.3 m: it must come to rest on
    // its legs; and dropped upside down it must not.
    for (attitude, feet) in [
        (UnitQuaternion::identity(), true),
        (
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI),
            false,
        ),
    ] {
        let mut release = Release::paper();
        release.attitude = attitude;
        release.shape_rad = [0.0; 5];
        release.com_height_m = 0.3;
        let mut f = Flight::new(&RobotModel::paper(), &release, FlightConfig::default()).unwrap();
        while f.touchdown().is_none() {
            f.advance(0.01);
        }
        let cfg = LandingConfig {
            duration_s: 1.0,
            ..LandingConfig::default()
        };
        let r = Landing::start(&f, cfg).unwrap().finish().unwrap();
        assert_eq!(r.on_feet, feet, "{r:?}");
        if feet {
            assert!(
                r.rest_tilt_front_deg < 5.0 && r.rest_tilt_back_deg < 5.0,
                "{r:?}"
            );
            assert!(r.resting_on[2] && r.resting_on[3] && !r.resting_on[0] && !r.resting_on[1]);
        }
    }
}

#[test]
fn landing_config_errors_are_clear() {
    let flight = touched_down(&PaperSchedule::baseline().to_table().unwrap());
    let bad = LandingConfig {
        substeps: 0,
        ..LandingConfig::default()
    };
    let e = Landing::start(&flight, bad).unwrap_err();
    assert!(e.to_string().contains("substeps"), "{e}");
    let mut f = Flight::new(
        &RobotModel::paper(),
        &Release::paper(),
        FlightConfig::default(),
    )
    .unwrap();
    f.advance(0.1);
    assert_eq!(
        Landing::start(&f, LandingConfig::default()).unwrap_err(),
        cat_env::landing::LandingError::NotTouchedDown
    );
    let follow = LandingConfig {
        servos: LandingServos::Follow,
        ..LandingConfig::default()
    };
    assert!(Landing::start(&flight, follow).is_ok());
}

#[test]
fn cat_env_goes_on_through_the_landing_when_asked() {
    use cat_env::{CatEnv, EnvConfig};
    let landing = LandingConfig {
        duration_s: 0.2,
        servos: LandingServos::Follow,
        ..LandingConfig::default()
    };
    let mut with = CatEnv::new(EnvConfig {
        landing: Some(landing),
        ..EnvConfig::default()
    })
    .unwrap();
    let mut without = CatEnv::new(EnvConfig::default()).unwrap();
    let run = |env: &mut CatEnv| {
        env.reset(Some(3)).unwrap();
        let mut touch_step = None;
        let mut n = 0;
        loop {
            let s = env.step(&[0.0; 5]).unwrap();
            n += 1;
            assert!(s.obs.iter().all(|x| x.is_finite()));
            assert!(env.observation_space().contains(&s.obs));
            if touch_step.is_none() && env.flight().touchdown().is_some() {
                touch_step = Some(n);
            }
            if s.terminated || s.truncated {
                assert!(s.terminated);
                return (touch_step.unwrap(), n, s.info.outcome.unwrap());
            }
        }
    };
    let (td0, n0, out0) = run(&mut without);
    let (td1, n1, out1) = run(&mut with);
    assert_eq!(td0, td1);
    assert_eq!(n0, td0, "without a landing the episode ends at touch-down");
    assert_eq!(n1 - td1, 10, "0.2 s of landing is 10 steps at 50 Hz");
    assert!(out0.landing.is_none());
    let report = out1.landing.expect("a landing report");
    assert!((report.duration_s - 0.2).abs() < 1e-9);
    // The landing's servo work is charged: the return differs by its cost and
    // the on-feet bonus only.
    let cost =
        cat_env::reward::RewardConfig::default().energy_per_j * report.energy_after_touchdown_j;
    let bonus = if report.on_feet { 20.0 } else { 0.0 };
    assert!((out1.episode_return - (out0.episode_return - cost + bonus)).abs() < 1e-9);
    with.step(&[0.0; 5]).unwrap_err();
}

#[test]
fn a_recorded_landing_has_a_sample_per_rapier_step_and_starts_from_the_flight() {
    let flight = touched_down(&PaperSchedule::baseline().to_table().unwrap());
    let cfg = LandingConfig {
        record_trace: true,
        duration_s: 0.1,
        ..LandingConfig::default()
    };
    let mut l = Landing::start(&flight, cfg).unwrap();
    let report = l.finish().unwrap();
    let steps = (0.1 / report.step_s).round() as usize;
    assert_eq!(l.trace().len(), steps);
    let first = l.trace()[0];
    let [tf, tb] = flight.tilts_deg();
    // One 1 ms step after touch-down the robot is still where the flight left it.
    assert!((first.tilt_front_deg - tf).abs() < 2.0 && (first.tilt_back_deg - tb).abs() < 2.0);
    assert!(l.trace().iter().any(|s| s.ground_force_n > 100.0));
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("landing.png");
    cat_policies::plot::landing(&path, l.trace()).unwrap();
    assert!(std::fs::metadata(&path).unwrap().len() > 10_000);
}

#[test]
fn the_outcome_of_a_handful_of_drops_does_not_hang_on_the_contact_model() {
    // Belly down from 0.3 m and 2 m, and upside down from 2 m, legs out and
    // waist straight, 2 N m servos holding: on its feet, on its feet, not,
    // whatever rapier's substeps (16, 32, 64) and the friction (0.6 to 1.0).
    let drops = [
        (0.0, 0.3, true),
        (0.0, 2.0, true),
        (std::f64::consts::PI, 2.0, false),
    ];
    for (substeps, friction) in [(16, 0.8), (32, 0.8), (64, 0.8), (16, 0.6), (16, 1.0)] {
        for (roll, height, feet) in drops {
            let mut release = Release::paper();
            release.attitude = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), roll);
            release.shape_rad = [0.0; 5];
            release.com_height_m = height;
            let mut f =
                Flight::new(&RobotModel::paper(), &release, FlightConfig::default()).unwrap();
            while f.touchdown().is_none() {
                f.advance(0.01);
            }
            let cfg = LandingConfig {
                duration_s: 1.0,
                substeps,
                friction,
                stall_torque_nm: 2.0,
                ..LandingConfig::default()
            };
            let r = Landing::start(&f, cfg).unwrap().finish().unwrap();
            assert_eq!(
                r.on_feet, feet,
                "{height} m, roll {roll}, {substeps} substeps, friction {friction}: {r:?}"
            );
        }
    }
}

//! Physics tests of the exact flight dynamics: each would catch a wrong model.

mod common;

use cat_env::dynamics::half_inertias;
use cat_env::dynamics::{MassProperties, FRONT};
use cat_env::nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};
use cat_env::table::{drive_table, fly_table, Ending};
use cat_env::ServoTable;
use cat_env::{Flight, FlightConfig, Release, RobotModel};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn free_fall(max_step_s: f64) -> FlightConfig {
    FlightConfig {
        max_step_s,
        ground: false,
        ..FlightConfig::default()
    }
}

/// A random asymmetric schedule: every servo gets its own rates, switching at
/// random times, within the servo limits (some beyond them, to exercise clipping).
fn random_table(seed: u64, rows: usize, horizon_s: f64) -> ServoTable {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut times: Vec<f64> = (0..rows)
        .map(|_| rng.random_range(0.0..horizon_s))
        .collect();
    times[0] = 0.0;
    times.sort_by(f64::total_cmp);
    times.dedup();
    let rates = times
        .iter()
        .map(|_| std::array::from_fn(|_| rng.random_range(-18.0..18.0)))
        .collect();
    ServoTable::new(times, rates).unwrap()
}

fn spun_release(seed: u64) -> Release {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut r = Release::paper();
    r.spin_rad_s = Vector3::from_fn(|_, _| rng.random_range(-1.0..1.0));
    r.attitude = UnitQuaternion::from_euler_angles(3.0, 0.3, -0.2);
    r.shape_rad = [0.3, 0.7, 0.5, 1.2, -0.4];
    r
}

#[test]
fn angular_momentum_is_conserved_through_random_asymmetric_schedules() {
    let model = RobotModel::paper();
    for seed in 0..6 {
        let release = if seed % 2 == 0 {
            Release::paper()
        } else {
            spun_release(seed)
        };
        let table = random_table(seed, 25, 0.6);
        let mut f = Flight::new(&model, &release, free_fall(5e-3)).unwrap();
        let l0 = f.initial_angular_momentum();
        for k in 1..=60 {
            drive_table(&mut f, &table, k as f64 * 0.01).unwrap();
            let err = (f.angular_momentum_world() - l0).norm();
            assert!(
                err < 1e-9,
                "seed {seed} t {}: |L - L0| = {err:e}",
                f.time_s()
            );
        }
    }
}

/// Angular momentum rebuilt from finite differences of every body's world pose:
/// a check that uses neither I_lock nor the shape momentum h. Central
/// differences at dt and 2 dt, Richardson-extrapolated to O(dt⁴).
#[test]
fn finite_difference_momentum_of_the_trajectory_is_zero() {
    let model = RobotModel::paper();
    let mp = MassProperties::new(&model);
    let table = random_table(42, 20, 0.5);
    let dt = 2e-5;
    let fd_momentum = |a: &Flight, b: &Flight, c: &Flight, d: f64| {
        let xc = b.com_position_at(b.time_s());
        let vc = (c.com_position_at(c.time_s()) - a.com_position_at(a.time_s())) / (2.0 * d);
        let mut l = Vector3::zeros();
        let mut scale = 0.0;
        for i in 0..4 {
            let dr = Rotation3::from_matrix_unchecked(
                c.body_rotation(i) * a.body_rotation(i).transpose(),
            );
            let w = dr.scaled_axis() / (2.0 * d);
            let v = (c.body_position(i) - a.body_position(i)) / (2.0 * d);
            let r1 = b.body_rotation(i);
            let inertia = r1 * Matrix3::from_diagonal(&mp.inertia_body[i]) * r1.transpose();
            let li = mp.mass[i] * (b.body_position(i) - xc).cross(&(v - vc)) + inertia * w;
            scale += li.norm();
            l += li;
        }
        (l, scale)
    };
    let mut f = Flight::new(&model, &Release::paper(), free_fall(1e-4)).unwrap();
    for target in [0.05, 0.15, 0.25, 0.35, 0.45] {
        let at = |f: &Flight, t: f64| {
            let mut g = f.clone();
            drive_table(&mut g, &table, t).unwrap();
            g
        };
        drive_table(&mut f, &table, target - 2.0 * dt).unwrap();
        let m1 = at(&f, target - dt);
        let c = at(&m1, target);
        let p1 = at(&c, target + dt);
        let p2 = at(&p1, target + 2.0 * dt);
        let (l1, scale) = fd_momentum(&m1, &c, &p1, dt);
        let (l2, _) = fd_momentum(&f, &c, &p2, 2.0 * dt);
        let l = (4.0 * l1 - l2) / 3.0;
        assert!(scale > 1e-2, "the bodies must be moving at t = {target}");
        assert!(
            l.norm() < 1e-8 * scale,
            "t = {target}: |L_fd| = {:e} (body sum {scale:e})",
            l.norm()
        );
        f = p2;
    }
}

#[test]
fn half_inertias_match_the_papers_eq_14_and_15() {
    let model = RobotModel::paper();
    for k in 0..=18 {
        let beta = (5.0 * k as f64).to_radians();
        let (i_s, i_a) = half_inertias(&model, beta);
        let eq14 = (1.6 * beta.cos().powi(2) + 2.8 * beta.cos() + 3.5) * 1e-3;
        let exact14 = (3.48 + 2.75 * beta.cos() + 1.64 * beta.cos().powi(2)) * 1e-3;
        assert!(
            (i_s - exact14).abs() < 5e-6,
            "I_s({k}) = {i_s} vs docs/model.md {exact14}"
        );
        assert!(
            (i_s - eq14).abs() < 1e-4,
            "I_s({k}) = {i_s} vs eq. (14) {eq14}"
        );
        let c = (std::f64::consts::FRAC_PI_6 - beta).cos();
        let eq15 = (1.4 * c * c + 3.1 * c + 5.1) * 1e-3;
        assert!(
            (i_a - eq15).abs() < 1e-4,
            "I({k}) = {i_a} vs eq. (15) {eq15}"
        );
    }
}

#[test]
fn servo_work_equals_the_change_of_kinetic_energy() {
    let model = RobotModel::paper();
    for seed in 0..4 {
        let release = if seed % 2 == 0 {
            Release::paper()
        } else {
            spun_release(seed)
        };
        let table = random_table(100 + seed, 20, 0.5);
        let mut f = Flight::new(&model, &release, free_fall(2.5e-4)).unwrap();
        // End mid-motion so the kinetic energy has changed.
        drive_table(&mut f, &table, 0.437).unwrap();
        let d_ke = f.kinetic_energy() - f.initial_kinetic_energy();
        let e = f.energy();
        let scale = e.total_j().max(d_ke.abs());
        assert!(
            d_ke.abs() > 1e-3,
            "seed {seed}: the schedule must leave motion"
        );
        let rel = (e.signed_total_j() - d_ke).abs() / scale;
        assert!(
            rel < 1e-9,
            "seed {seed}: ∫τ·q̇ = {} vs ΔT = {d_ke}: {rel:e}",
            e.signed_total_j()
        );
    }
}

fn flip_of(table: &ServoTable, release: &Release, h: f64) -> f64 {
    let (s, f) = fly_table(
        &RobotModel::paper(),
        release,
        table,
        Ending::FreeFall { time_s: 0.55 },
        h,
    )
    .unwrap();
    assert!(s.flip_deg.is_finite());
    f.signed_flip_rad().to_degrees()
}

#[test]
fn flip_converges_at_fourth_order() {
    // Spinning release, every servo at its own constant rate. Past the first
    // ramps and before any joint nears a limit there is no servo event, so the
    // steps are uniform (10, 5 and 2.5 ms, the largest steps allowed) and the
    // error must fall as h⁴.
    let model = RobotModel::paper();
    let mut f = Flight::new(&model, &spun_release(3), free_fall(1e-4)).unwrap();
    f.set_servo_rates(&[2.0, -1.5, 9.0, 1.0, -6.0]).unwrap();
    f.advance(0.02);
    let window = 0.2;
    let run = |n: usize| {
        let mut g = f.clone();
        g.set_max_step(window / n as f64).unwrap();
        g.advance(window);
        g.signed_flip_rad().to_degrees()
    };
    let reference = run(2000);
    let errs: Vec<f64> = [20, 40, 80]
        .iter()
        .map(|&n| (run(n) - reference).abs())
        .collect();
    for w in errs.windows(2) {
        let ratio = w[0] / w[1];
        assert!(
            (13.0..19.0).contains(&ratio),
            "errors {errs:?}: ratio {ratio} is not ~16"
        );
    }
}

#[test]
fn paper_schedule_flip_is_converged_at_the_default_step() {
    let table = common::paper_baseline();
    let r = Release::paper();
    let fine = flip_of(&table, &r, 1e-4);
    let default = flip_of(&table, &r, cat_env::flight::DEFAULT_MAX_STEP_S);
    assert!((fine - default).abs() < 1e-3, "{default} vs {fine}");
}

#[test]
fn negated_twists_give_the_mirrored_flip() {
    let model = RobotModel::paper();
    let table = common::paper_baseline();
    let mirrored = table.mirrored();
    for (a, b) in table.rates.iter().zip(&mirrored.rates) {
        assert_eq!([a[0], a[1], -a[2], a[3], -a[4]], *b);
    }
    let ending = Ending::FreeFall { time_s: 0.65 };
    let (a, fa) = fly_table(&model, &Release::paper(), &table, ending, 5e-3).unwrap();
    let (b, fb) = fly_table(&model, &Release::paper(), &mirrored, ending, 5e-3).unwrap();
    assert!(a.flip_deg > 90.0);
    assert!((fa.signed_flip_rad() + fb.signed_flip_rad()).abs() < 1e-12);
    assert!((a.tilt_front_deg - b.tilt_front_deg).abs() < 1e-9);
    assert!((a.energy.total_j() - b.energy.total_j()).abs() < 1e-12);
    // Mirror in the world's x-z plane: the y component of F's position flips.
    let (pa, pb) = (fa.body_position(FRONT), fb.body_position(FRONT));
    assert!(
        (pa.y + pb.y).abs() < 1e-12 && (pa.x - pb.x).abs() < 1e-12 && (pa.z - pb.z).abs() < 1e-12
    );
}

#[test]
fn gravity_does_not_change_the_rotation() {
    let model = RobotModel::paper();
    let table = random_table(9, 15, 0.5);
    let release = spun_release(5);
    let run = |g: f64, v: Vector3<f64>| {
        let mut r = release;
        r.com_velocity_m_s = v;
        let cfg = FlightConfig {
            gravity_m_s2: g,
            ..free_fall(5e-3)
        };
        let mut f = Flight::new(&model, &r, cfg).unwrap();
        drive_table(&mut f, &table, 0.6).unwrap();
        f
    };
    let a = run(9.81, Vector3::zeros());
    let b = run(0.0, Vector3::new(1.0, -2.0, 3.0));
    for i in 0..4 {
        assert!((a.body_rotation(i) - b.body_rotation(i)).norm() < 1e-14);
    }
    assert_eq!(a.energy(), b.energy());
    let drop = a.com_position_at(0.6).z - b.com_position_at(0.6).z;
    assert!((drop - (-0.5 * 9.81 * 0.36 - 1.8)).abs() < 1e-12);
}

#[test]
fn held_servos_keep_a_torque_free_rotation() {
    let model = RobotModel::paper();
    let mut release = spun_release(11);
    release.spin_rad_s = Vector3::new(2.0, -1.0, 3.0);
    let mut f = Flight::new(&model, &release, free_fall(2e-3)).unwrap();
    let (l0, t0) = (f.initial_angular_momentum(), f.initial_kinetic_energy());
    let mut max_omega_change: f64 = 0.0;
    let w0 = f.base_angular_velocity_world();
    for _ in 0..100 {
        f.advance(0.01);
        assert!((f.angular_momentum_world() - l0).norm() < 1e-9 * l0.norm());
        assert!((f.kinetic_energy() - t0).abs() < 1e-9 * t0);
        max_omega_change = max_omega_change.max((f.base_angular_velocity_world() - w0).norm());
        assert_eq!(f.joint_rates(), [0.0; 5]);
    }
    // A general rigid body's angular velocity precesses: the rotation is not trivial.
    assert!(max_omega_change > 0.1, "{max_omega_change}");
    assert_eq!(f.energy().total_j(), 0.0);
}

#[test]
fn touchdown_is_located_to_a_microsecond() {
    let model = RobotModel::paper();
    let table = common::paper_baseline();
    let t = |h: f64| {
        let (s, f) = fly_table(&model, &Release::paper(), &table, Ending::DROP, h).unwrap();
        assert!(
            f.clearance_m().abs() < 1e-9,
            "clearance {}",
            f.clearance_m()
        );
        s.touchdown.unwrap().time_s
    };
    let (coarse, fine) = (t(5e-3), t(2e-4));
    assert!((coarse - fine).abs() < 1e-6, "{coarse} vs {fine}");
    assert!(
        (0.60..0.64).contains(&fine),
        "docs/model.md: about 0.62 s, got {fine}"
    );
}

//! The sensor and servo errors of the `robust` preset, seen through the
//! environment: off in `paper`, seeded, and with their stated effect.

use cat_env::spaces::pack_observation;
use cat_env::{ActionMode, CatEnv, EnvConfig, Preset, RobotModel, SensorDraw, SensorErrors};
use cat_env::{OBS_DIM, OBS_HEIGHT_ESTIMATE};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn env(preset: Preset) -> CatEnv {
    CatEnv::new(EnvConfig::for_preset(
        preset,
        RobotModel::paper(),
        ActionMode::Normalized,
    ))
    .unwrap()
}

#[test]
fn the_paper_preset_observes_the_exact_state() {
    let mut e = env(Preset::Paper);
    assert!(e.config().randomization.sensors.is_exact());
    e.reset(Some(3)).unwrap();
    assert_eq!(*e.sensor_errors(), SensorDraw::EXACT);
    // The release side: the sign of the true gravity y at release.
    let side = match e.true_state().front_gravity.y >= 0.0 {
        true => 1.0,
        false => -1.0,
    };
    for _ in 0..40 {
        let s = e.step(&[0.3, -0.2, 0.9, 0.5, -0.7]).unwrap();
        let mut truth = e.true_state();
        // In free fall the height estimate is the centre of mass's height, exactly.
        truth.estimated_height_m = truth.com_height_m;
        truth.release_side = side;
        let want = pack_observation(&truth);
        for (i, (o, w)) in s.obs.iter().zip(&want).enumerate() {
            let tol = if i == OBS_HEIGHT_ESTIMATE { 1e-6 } else { 0.0 };
            assert!((o - w).abs() <= tol, "obs[{i}]");
        }
        if s.terminated || s.truncated {
            return;
        }
    }
    panic!("the drop did not end");
}

#[test]
fn the_robust_preset_draws_its_errors_from_the_seed() {
    let run = |seed: u64| {
        let mut e = env(Preset::Robust);
        let (mut obs, _) = e.reset(Some(seed)).unwrap();
        let mut all = vec![obs];
        let draw = *e.sensor_errors();
        for _ in 0..10 {
            obs = e.step(&[0.5; 5]).unwrap().obs;
            all.push(obs);
        }
        (draw, all)
    };
    let (d1, o1) = run(11);
    assert_ne!(d1, SensorDraw::EXACT);
    assert_eq!(run(11), (d1, o1.clone()));
    assert_ne!(run(12).1, o1);
    // The errors are there: the observed gyro is not the true one.
    let mut e = env(Preset::Robust);
    e.reset(Some(11)).unwrap();
    let s = e.step(&[0.5; 5]).unwrap();
    let truth = pack_observation(&e.true_state());
    let gyro = cat_env::spaces::OBS_GYRO;
    assert!((0..3).all(|k| s.obs[gyro + k] != truth[gyro + k]));
}

/// From rest, a full-rate command applied `L` periods late leaves each joint
/// accelerating at its limit for (1 − L) periods: its rate after one step
/// is α (1 − L) dt (below the rate limit).
#[test]
fn a_late_command_accelerates_the_joints_for_the_rest_of_the_period() {
    let mut e = env(Preset::Robust);
    let mut seen = Vec::new();
    for seed in 0..30 {
        let (_, info) = e.reset(Some(seed)).unwrap();
        let late = e.sensor_errors().latency_periods;
        e.step(&[0.0, 0.0, 1.0, 0.0, 1.0]).unwrap();
        let dt = 1.0 / e.config().control_hz;
        let rates = e.flight().joint_rates();
        for j in [2, 4] {
            let a = info.model.servos.accel_limit_rad_s2[j];
            let want = (a * (1.0 - late) * dt).min(info.model.joint_rate_limits()[j]);
            assert!(
                (rates[j] - want).abs() < 1e-9,
                "seed {seed} joint {j}: {} vs {want}",
                rates[j]
            );
        }
        seen.push(late);
    }
    assert!(
        seen.iter().any(|l| *l < 0.2) && seen.iter().any(|l| *l > 0.8),
        "{seen:?}"
    );
}

#[test]
fn each_servo_s_rate_and_acceleration_limits_spread_by_15_percent() {
    let r = Preset::Robust.randomization();
    let base = RobotModel::paper();
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let n = 20_000;
    let mut rate = vec![Vec::new(); 5];
    let mut accel = vec![Vec::new(); 5];
    for _ in 0..n {
        let (m, _) = r.sample(&base, &mut rng);
        for j in 0..5 {
            rate[j].push(m.servos.rate_limit_rad_s[j] / base.servos.rate_limit_rad_s[j] - 1.0);
            accel[j].push(m.servos.accel_limit_rad_s2[j] / base.servos.accel_limit_rad_s2[j] - 1.0);
        }
    }
    let stats = |x: &[f64]| {
        let m = x.iter().sum::<f64>() / x.len() as f64;
        let sd = (x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / x.len() as f64).sqrt();
        (m, sd, x.iter().fold(0f64, |a, v| a.max(v.abs())))
    };
    for j in 0..5 {
        for (what, x) in [("rate", &rate[j]), ("accel", &accel[j])] {
            let (m, sd, max) = stats(x);
            assert!(m.abs() < 0.005, "{what} {j}: mean {m}");
            assert!(
                (sd - 0.15 / 3f64.sqrt()).abs() < 0.003,
                "{what} {j}: sd {sd}"
            );
            assert!(max <= 0.15 + 1e-12 && max > 0.149, "{what} {j}: max {max}");
        }
    }
    // Per servo: the spreads of two servos are independent.
    let c: f64 = rate[0]
        .iter()
        .zip(&rate[1])
        .map(|(a, b)| a * b)
        .sum::<f64>()
        / n as f64;
    assert!(c.abs() < 0.15f64.powi(2) / 3.0 * 0.05, "{c}");
    assert_eq!(Preset::Paper.randomization().servo_accel_spread, 0.0);
    assert!(Preset::Paper.randomization().sensors == SensorErrors::NONE);
}

/// With exact sensors and the nominal masses, the firmware's momentum
/// estimate (the release gyro times the release shape's locked inertia,
/// carried by the attitude) is the true angular momentum all the way down:
/// the momentum is conserved in flight.
#[test]
fn the_momentum_estimate_is_the_conserved_momentum_with_exact_sensors() {
    use cat_env::{OBS_ANGULAR_MOMENTUM, OBS_MOMENTUM_ESTIMATE};
    use rand::Rng;
    let mut cfg =
        EnvConfig::for_preset(Preset::Robust, RobotModel::paper(), ActionMode::Normalized);
    cfg.randomization.sensors = SensorErrors::NONE;
    cfg.randomization.mass_spread = 0.0;
    let mut e = CatEnv::new(cfg).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let mut largest = 0f32;
    for seed in 0..10 {
        let (mut obs, _) = e.reset(Some(seed)).unwrap();
        loop {
            for k in 0..3 {
                let (truth, est) = (
                    obs[OBS_ANGULAR_MOMENTUM + k],
                    obs[OBS_MOMENTUM_ESTIMATE + k],
                );
                assert!(
                    (truth - est).abs() < 1e-6,
                    "seed {seed}: {est} against {truth}"
                );
                largest = largest.max(truth.abs());
            }
            let a: [f32; 5] = std::array::from_fn(|_| rng.random_range(-1.0..1.0));
            let s = e.step(&a).unwrap();
            if s.terminated || s.truncated {
                break;
            }
            obs = s.obs;
        }
    }
    assert!(largest > 0.01, "the releases spin: {largest}");
}

/// With the robust errors, the estimate is off by what the nominal inertia,
/// the release gyro's bias and noise, and the attitude error make of it:
/// within 15 % of the momentum plus what the bias gives.
#[test]
fn the_momentum_estimate_errs_by_its_sources_with_the_robust_errors() {
    use cat_env::{OBS_ANGULAR_MOMENTUM, OBS_MOMENTUM_ESTIMATE};
    let mut e = env(Preset::Robust);
    let mut worst = 0f64;
    for seed in 0..200 {
        let (obs, info) = e.reset(Some(seed)).unwrap();
        let l = |o: usize| nalgebra_v(&obs, o);
        let (truth, est) = (l(OBS_ANGULAR_MOMENTUM), l(OBS_MOMENTUM_ESTIMATE));
        let inertia = cat_env::sensors::release_inertia(&info.model, &info.release.shape_rad);
        let bias = (inertia * e.sensor_errors().gyro_bias_rad_s).norm();
        let rel = (est - truth).norm() / (0.15 * truth.norm() + 2.0 * bias + 1e-4);
        worst = worst.max(rel);
    }
    assert!(worst < 1.0, "{worst}");
}

fn nalgebra_v(obs: &[f32; OBS_DIM], at: usize) -> cat_env::nalgebra::Vector3<f64> {
    cat_env::nalgebra::Vector3::new(obs[at] as f64, obs[at + 1] as f64, obs[at + 2] as f64)
}

/// The sensor ablation flies the very releases of the preset: the same seed
/// gives the same robot and release, and only the observations differ.
#[test]
fn without_sensor_errors_keeps_the_releases_and_drops_the_errors() {
    let robust = EnvConfig::for_preset(Preset::Robust, RobotModel::paper(), ActionMode::Normalized);
    let exact = EnvConfig {
        randomization: robust.randomization.without_sensor_errors(),
        ..robust
    };
    assert_eq!(exact.randomization.sensors, SensorErrors::NONE);
    let (mut a, mut b) = (CatEnv::new(robust).unwrap(), CatEnv::new(exact).unwrap());
    for seed in 0..20 {
        let ((obs_a, info_a), (obs_b, info_b)) =
            (a.reset(Some(seed)).unwrap(), b.reset(Some(seed)).unwrap());
        assert_eq!(info_a.release, info_b.release, "seed {seed}");
        assert_eq!(info_a.model, info_b.model, "seed {seed}");
        assert_ne!(
            obs_a, obs_b,
            "seed {seed}: the errors were on in one of them"
        );
    }
}

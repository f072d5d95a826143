//! Gymnasium-style conformance of CatEnv and VecEnv, a random-action fuzz over
//! the `robust` preset, and the bad-action cases.

use cat_env::{ActionMode, CatEnv, EnvConfig, EnvError, Randomization, VecEnv};
use cat_env::{ACT_DIM, OBS_DIM};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn robust(mode: ActionMode) -> EnvConfig {
    EnvConfig {
        randomization: Randomization::ROBUST,
        action_mode: mode,
        ..EnvConfig::default()
    }
}

fn random_action(rng: &mut ChaCha8Rng, scale: f32) -> [f32; ACT_DIM] {
    std::array::from_fn(|_| rng.random_range(-scale..scale))
}

#[test]
fn spaces_contain_every_observation_and_flags_are_exclusive() {
    let mut env = CatEnv::new(robust(ActionMode::Normalized)).unwrap();
    let space = env.observation_space();
    assert_eq!(space.shape(), [OBS_DIM]);
    assert_eq!(env.action_space().shape(), [ACT_DIM]);
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let (mut obs, _) = env.reset(Some(3)).unwrap();
    let mut episodes = 0;
    while episodes < 40 {
        assert!(space.contains(&obs), "{obs:?}");
        // The flight never reaches the bounds declared for unbounded
        // quantities, so clamping into the space leaves its observations as
        // they are (the gyro's full scale, the momentum's range, ± g t_max).
        for i in (12..15).chain([20]).chain(24..27) {
            assert!(
                obs[i] > space.low[i] && obs[i] < space.high[i],
                "{i}: {obs:?}"
            );
        }
        let s = env.step(&random_action(&mut rng, 1.2)).unwrap();
        assert!(!(s.terminated && s.truncated));
        obs = s.obs;
        if s.terminated || s.truncated {
            assert!(space.contains(&obs), "final {obs:?}");
            let out = s
                .info
                .outcome
                .expect("an ended episode reports its outcome");
            assert_eq!(out.touchdown_s.is_some(), s.terminated);
            episodes += 1;
            obs = env.reset(None).unwrap().0;
        }
    }
}

#[test]
fn seeded_resets_and_steps_are_deterministic() {
    let run = || {
        let mut env = CatEnv::new(robust(ActionMode::ServoRates)).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let (o, info) = env.reset(Some(77)).unwrap();
        let mut trace = vec![o.to_vec()];
        for _ in 0..20 {
            let s = env.step(&random_action(&mut rng, 15.0)).unwrap();
            trace.push(s.obs.to_vec());
            trace.push(vec![s.reward as f32]);
            if s.terminated || s.truncated {
                break;
            }
        }
        (trace, info.release.com_height_m)
    };
    assert_eq!(run(), run());
    let mut env = CatEnv::new(robust(ActionMode::ServoRates)).unwrap();
    let a = env.reset(Some(1)).unwrap().1.release;
    let b = env.reset(Some(2)).unwrap().1.release;
    assert_ne!(a, b, "different seeds give different releases");
}

#[test]
fn bad_actions_are_refused_and_leave_the_state_untouched() {
    let mut env = CatEnv::new(EnvConfig::default()).unwrap();
    env.reset(Some(0)).unwrap();
    env.step(&[1.0; ACT_DIM]).unwrap();
    let before = env.observe();
    for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
        let mut a = [0.5; ACT_DIM];
        a[3] = bad;
        assert!(matches!(
            env.step(&a),
            Err(EnvError::NonFiniteAction { index: 3, .. })
        ));
        assert_eq!(env.observe(), before);
    }
    // Out of bounds: clipped and reported.
    let s = env.step(&[100.0, 0.0, -100.0, 0.0, 0.0]).unwrap();
    assert_eq!(s.info.clipped, [true, false, true, false, false]);
}

#[test]
fn stepping_after_the_end_is_an_error() {
    let mut env = CatEnv::new(EnvConfig::default()).unwrap();
    env.reset(Some(0)).unwrap();
    loop {
        let s = env.step(&[0.0; ACT_DIM]).unwrap();
        if s.terminated || s.truncated {
            assert!(s.terminated, "a 2 m drop lands within 1.5 s");
            break;
        }
    }
    assert_eq!(env.step(&[0.0; ACT_DIM]), Err(EnvError::EpisodeOver));
}

#[test]
fn vec_env_autoreset_keeps_the_final_observation_and_outcome() {
    let mut v = VecEnv::new(robust(ActionMode::Normalized), 4, 2, 9).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let mut ended = 0;
    for _ in 0..200 {
        let actions: Vec<f32> = (0..4 * ACT_DIM)
            .map(|_| rng.random_range(-1.0..1.0))
            .collect();
        v.step(&actions).unwrap();
        for i in 0..4 {
            let done = v.terminated[i] || v.truncated[i];
            assert_eq!(done, v.final_outcome[i].is_some());
            if done {
                ended += 1;
                // The new episode starts at t = 0; the final observation is from the end.
                assert_eq!(v.obs[i * OBS_DIM + 18], 0.0);
                assert!(v.final_obs[i * OBS_DIM + 18] > 0.1);
            }
        }
    }
    assert!(ended >= 8, "{ended}");
}

#[test]
fn vec_env_is_bit_for_bit_the_same_for_any_thread_count() {
    let run = |threads: usize| {
        let mut v = VecEnv::new(robust(ActionMode::Normalized), 6, threads, 1234).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        let mut out = Vec::new();
        for _ in 0..120 {
            let actions: Vec<f32> = (0..6 * ACT_DIM)
                .map(|_| rng.random_range(-1.0..1.0))
                .collect();
            v.step(&actions).unwrap();
            out.extend(v.obs.iter().map(|x| u64::from(x.to_bits())));
            out.extend(v.rewards.iter().map(|x| x.to_bits()));
        }
        out
    };
    assert_eq!(run(1), run(2));
    assert_eq!(run(1), run(3));
}

#[test]
fn vec_env_refuses_a_nan_before_any_environment_moves() {
    let mut v = VecEnv::new(EnvConfig::default(), 3, 1, 0).unwrap();
    let before = v.obs.clone();
    let mut a = vec![0.0; 3 * ACT_DIM];
    a[2 * ACT_DIM + 1] = f32::NAN;
    assert!(matches!(
        v.step(&a),
        Err(EnvError::NonFiniteAction { index: 1, .. })
    ));
    assert_eq!(v.obs, before);
}

/// A million random control steps over the `robust` preset: no NaN anywhere,
/// L conserved in flight.
#[test]
fn random_action_fuzz_robust_preset() {
    let n = 16;
    let steps_per_env = 62_500;
    let mut v = VecEnv::new(robust(ActionMode::Normalized), n, 2, 99).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut actions = vec![0.0f32; n * ACT_DIM];
    for k in 0..steps_per_env {
        for a in actions.iter_mut() {
            *a = rng.random_range(-1.3..1.3);
        }
        v.step(&actions).unwrap();
        assert!(
            v.obs.iter().all(|x| x.is_finite()),
            "NaN in observations at step {k}"
        );
        assert!(
            v.rewards.iter().all(|x| x.is_finite()),
            "NaN in rewards at step {k}"
        );
        if k % 97 == 0 {
            for e in v.envs() {
                let f = e.flight();
                let l0 = f.initial_angular_momentum();
                let err = (f.angular_momentum_world() - l0).norm();
                assert!(err < 1e-9 * (1.0 + l0.norm()), "|L - L0| = {err:e}");
            }
        }
    }
}

#[test]
fn the_mirror_image_of_an_episode_is_an_episode() {
    // The robot is symmetric about S's x-z plane. A mirrored release, flown
    // with mirrored actions, must give the mirrored observations
    // (MIRROR_OBS_SIGN, MIRROR_ACT_SIGN) and the same reward, energy and tilts.
    use cat_env::{SensorErrors, MIRROR_ACT_SIGN, MIRROR_OBS_SIGN};
    // The symmetry is the dynamics': the sensors' drawn errors are not
    // mirrored (and `reset_to` flies the twin with exact sensors).
    let mut cfg = robust(ActionMode::Normalized);
    cfg.randomization.sensors = SensorErrors::NONE;
    let mut rng = ChaCha8Rng::seed_from_u64(17);
    for episode in 0..4 {
        let mut env = CatEnv::new(cfg).unwrap();
        let (obs0, info) = env.reset(Some(100 + episode)).unwrap();
        assert!(
            info.release.spin_rad_s.norm() > 0.0,
            "an asymmetric release"
        );
        let mut twin = CatEnv::new(cfg).unwrap();
        let mut twin_obs = twin
            .reset_to(&info.model, &info.release.mirrored())
            .unwrap();
        let mut obs = obs0;
        for step in 0.. {
            for i in 0..OBS_DIM {
                let want = MIRROR_OBS_SIGN[i] * obs[i];
                assert!(
                    (twin_obs[i] - want).abs() < 1e-5,
                    "episode {episode} step {step} obs[{i}]: {} against {want}",
                    twin_obs[i]
                );
            }
            let a = random_action(&mut rng, 1.0);
            let b: [f32; ACT_DIM] = std::array::from_fn(|j| MIRROR_ACT_SIGN[j] * a[j]);
            let (s, t) = (env.step(&a).unwrap(), twin.step(&b).unwrap());
            assert!((s.reward - t.reward).abs() < 1e-9 * (1.0 + s.reward.abs()));
            assert_eq!(s.terminated, t.terminated);
            if s.terminated || s.truncated {
                let (o, p) = (s.info.outcome.unwrap(), t.info.outcome.unwrap());
                assert!((o.tilt_front_deg - p.tilt_front_deg).abs() < 1e-6);
                assert!((o.tilt_back_deg - p.tilt_back_deg).abs() < 1e-6);
                assert!((o.energy.total_j() - p.energy.total_j()).abs() < 1e-9);
                assert!(step > 10, "a whole flight");
                break;
            }
            (obs, twin_obs) = (s.obs, t.obs);
        }
    }
}

#[test]
fn the_release_spread_can_be_widened_between_resets() {
    let (paper, robust) = (Randomization::PAPER, Randomization::ROBUST);
    assert_eq!(paper.lerp(&robust, 0.0), paper);
    assert_eq!(paper.lerp(&robust, 1.0), robust);
    assert_eq!(paper.lerp(&robust, 7.0), robust, "s is clamped to [0, 1]");
    let half = paper.lerp(&robust, 0.5);
    assert_eq!(half.drop_height_m, [1.6, 2.5]);
    assert_eq!(
        (half.roll_deg, half.pitch_deg, half.spin_rad_s),
        (22.5, 10.0, 0.5)
    );

    let mut env = CatEnv::new(EnvConfig::default()).unwrap();
    let (_, exact) = env.reset(Some(3)).unwrap();
    env.set_randomization(half).unwrap();
    let mut heights = Vec::new();
    for k in 0..200 {
        let (_, info) = env.reset(Some(k)).unwrap();
        let h = info.release.com_height_m;
        assert!((1.6..=2.5).contains(&h), "height {h}");
        assert!(info.release.spin_rad_s.norm() <= 0.5 + 1e-12);
        // Roll and pitch stay within the half spread: the belly normal is
        // at most 22.5° + 10° away from straight up at release.
        let up = info.release.attitude * nalgebra::Vector3::new(0.0, 0.0, -1.0);
        assert!(up.z.acos().to_degrees() <= 32.5 + 1e-9, "{up:?}");
        heights.push(h);
    }
    assert!(heights.iter().any(|h| *h < 1.8) && heights.iter().any(|h| *h > 2.3));
    // Back to none: the exact release again, whatever the seed.
    env.set_randomization(paper).unwrap();
    assert_eq!(env.reset(Some(99)).unwrap().1.release, exact.release);
    // A spread that cannot be sampled is refused, naming the field, and the old one kept.
    for (bad, field) in [
        (
            Randomization {
                roll_deg: -1.0,
                ..robust
            },
            "roll_deg",
        ),
        (
            Randomization {
                drop_height_m: [3.0, 1.2],
                ..robust
            },
            "drop_height_m[1]",
        ),
        (
            Randomization {
                spin_rad_s: f64::NAN,
                ..robust
            },
            "spin_rad_s",
        ),
        (
            Randomization {
                mass_spread: 1.0,
                ..robust
            },
            "mass_spread",
        ),
    ] {
        match env.set_randomization(bad) {
            Err(EnvError::Randomization(e)) => assert_eq!(e.field, field, "{e}"),
            other => panic!("{bad:?} gave {other:?}"),
        }
        assert_eq!(env.config().randomization, paper);
    }
}

#[test]
fn the_angular_momentum_observation_is_the_release_momentum_seen_from_the_front_half() {
    // The angular momentum about the centre of mass, in the front half's
    // axes, checked against an independent sum over the bodies,
    // Σ m (r − r_c) × (v − v_c) + R I Rᵀ ω, from their poses and velocities:
    // in flight it is the release's momentum at every step (the exact drop has
    // none), after touch-down the rapier robot's own.
    use cat_env::dynamics::{MassProperties, FRONT};
    use cat_env::nalgebra::{Matrix3, Vector3};
    use cat_env::{LandingConfig, LandingServos, OBS_ANGULAR_MOMENTUM as L};
    let l_of = |obs: &[f32; OBS_DIM]| Vector3::new(obs[L], obs[L + 1], obs[L + 2]).cast::<f64>();
    // (mass, inertia, rotation, position, velocity, angular velocity) per body.
    type Body = (
        f64,
        Vector3<f64>,
        Matrix3<f64>,
        Vector3<f64>,
        Vector3<f64>,
        Vector3<f64>,
    );
    let sum_over = |bodies: &[Body], front: &Matrix3<f64>| {
        let m: f64 = bodies.iter().map(|b| b.0).sum();
        let c = bodies.iter().map(|b| b.0 * b.3).sum::<Vector3<f64>>() / m;
        let vc = bodies.iter().map(|b| b.0 * b.4).sum::<Vector3<f64>>() / m;
        let l: Vector3<f64> = bodies
            .iter()
            .map(|(m, i, r, p, v, w)| {
                *m * (p - c).cross(&(v - vc)) + r * Matrix3::from_diagonal(i) * r.transpose() * w
            })
            .sum();
        front.transpose() * l
    };
    let mut rng = ChaCha8Rng::seed_from_u64(5);

    let mut exact = CatEnv::new(EnvConfig::default()).unwrap();
    let (mut obs, _) = exact.reset(Some(0)).unwrap();
    loop {
        assert_eq!(l_of(&obs), Vector3::zeros(), "the exact drop has no spin");
        let s = exact.step(&random_action(&mut rng, 1.0)).unwrap();
        if s.terminated || s.truncated {
            break;
        }
        obs = s.obs;
    }

    let landing = LandingConfig {
        duration_s: 0.1,
        servos: LandingServos::Follow,
        ..LandingConfig::default()
    };
    let cfg = EnvConfig {
        landing: Some(landing),
        ..robust(ActionMode::Normalized)
    };
    for episode in 0..3 {
        let mut env = CatEnv::new(cfg).unwrap();
        let (mut obs, _) = env.reset(Some(40 + episode)).unwrap();
        let released = env.flight().initial_angular_momentum();
        assert!(released.norm() > 1e-3, "a spinning release: {released}");
        let (mut in_flight, mut on_ground) = (0, 0);
        loop {
            let l = l_of(&obs);
            if let Some(landing) = env.landing() {
                let r = landing.robot();
                let bodies: Vec<Body> = (0..6)
                    .map(|i| {
                        let (v, w) = r.body_velocity(i);
                        let (rot, p) = (r.body_rotation(i), r.body_position(i));
                        (r.body_mass(i), r.body_inertia(i), rot, p, v, w)
                    })
                    .collect();
                let want = sum_over(&bodies, &r.body_rotation(FRONT));
                assert!(
                    (l - want).norm() < 1e-5 * (1.0 + want.norm()),
                    "{l} against {want}"
                );
                on_ground += 1;
            } else {
                let f = env.flight();
                let mp = MassProperties::new(f.model());
                let bodies: Vec<Body> = (0..4)
                    .map(|i| {
                        let (rot, p) = (f.body_rotation(i), f.body_position(i));
                        let (v, w) = (f.body_velocity_world(i), f.body_angular_velocity_world(i));
                        (mp.mass[i], mp.inertia_body[i], rot, p, v, w)
                    })
                    .collect();
                let front = f.body_rotation(FRONT);
                let want = sum_over(&bodies, &front);
                assert!((l - want).norm() < 1e-6, "{l} against {want}");
                let world = front * l;
                assert!(
                    (world - released).norm() < 1e-6,
                    "{world} against {released}"
                );
                in_flight += 1;
            }
            let s = env.step(&random_action(&mut rng, 1.0)).unwrap();
            if s.terminated || s.truncated {
                break;
            }
            obs = s.obs;
        }
        assert!(in_flight > 10 && on_ground > 0, "{in_flight} {on_ground}");
    }
}

#[test]
fn the_still_term_is_paid_on_the_servo_rates_at_touch_down() {
    // Only the still term, and a release 0.3 m up: a robot whose servos are
    // stopped at touch-down earns all of it, one still turning the share its
    // rates at touch-down give, whatever its tilt.
    use cat_env::{Release, RewardConfig, RobotModel};
    let reward = RewardConfig {
        energy_per_j: 0.0,
        upright: 0.0,
        precise: 0.0,
        ready: 0.0,
        feet_first: 0.0,
        success: 0.0,
        ..RewardConfig::default()
    };
    let cfg = EnvConfig {
        reward,
        action_mode: ActionMode::ServoRates,
        ..EnvConfig::default()
    };
    let release = Release {
        com_height_m: 0.3,
        ..Release::paper()
    };
    let episode = |action: [f32; ACT_DIM]| {
        let mut env = CatEnv::new(cfg).unwrap();
        env.reset_to(&RobotModel::paper(), &release).unwrap();
        let mut ret = 0.0;
        loop {
            let s = env.step(&action).unwrap();
            ret += s.reward;
            if s.terminated {
                return (ret, env.flight().joint_rates());
            }
            assert!(!s.truncated);
        }
    };
    let (still, rates) = episode([0.0; ACT_DIM]);
    assert_eq!(rates, [0.0; 5]);
    assert!((still - reward.still).abs() < 1e-12, "{still}");
    let (turning, rates) = episode([0.0, 0.0, 3.0, 0.0, -3.0]);
    let sum: f64 = rates.iter().map(|q| q.abs()).sum();
    assert!(sum > 1.0, "the twist pair turns at touch-down: {rates:?}");
    let want = reward.still * reward.still_scale_rad_s / (reward.still_scale_rad_s + sum);
    assert!((turning - want).abs() < 1e-12, "{turning} vs {want}");
}

/// The outcome's success is the model's (both tilts ≤ 10°, landing-ready),
/// whatever bound the reward's bonus is given: at 180° the bonus is paid on
/// every landing-ready touch-down, the outcome's success still only ≤ 10°.
#[test]
fn the_outcome_success_is_the_models_whatever_the_bonus_bound() {
    let mut cfg = robust(ActionMode::Normalized);
    cfg.reward.success_tilt_deg = 180.0;
    let mut env = CatEnv::new(cfg).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut ready_past_10 = 0;
    for k in 0..200 {
        env.reset(Some(k)).unwrap();
        // Half with every command at its low end: legs extended, waist
        // straight (landing-ready), and a tilt that is seldom within 10°.
        let o = loop {
            let a = match k % 2 {
                0 => [-1.0; ACT_DIM],
                _ => random_action(&mut rng, 1.0),
            };
            let s = env.step(&a).unwrap();
            if let Some(o) = s.info.outcome {
                break o;
            }
        };
        let bound = cat_env::reward::SUCCESS_TILT_DEG;
        let within = o.tilt_front_deg <= bound && o.tilt_back_deg <= bound;
        let model = o.touchdown_s.is_some() && within && o.landing_ready;
        assert_eq!(o.success, model, "release {k}: {o:?}");
        ready_past_10 += (o.touchdown_s.is_some() && o.landing_ready && !within) as usize;
    }
    // Landings the bonus pays for and the outcome does not count: the case.
    assert!(
        ready_past_10 > 0,
        "no landing-ready touch-down past 10° in 200"
    );
}

#[test]
fn a_model_the_release_spread_pushes_out_of_bounds_is_refused_at_construction() {
    use cat_env::{EnvConfig, Preset, RobotModel};
    let mut model = RobotModel::paper();
    model.torso.mass_kg = 1000.0; // at the bound: the robust +10 % passes it
    let exact = EnvConfig::for_preset(Preset::Paper, model, ActionMode::Normalized);
    assert!(CatEnv::new(exact).is_ok());
    let robust = EnvConfig::for_preset(Preset::Robust, model, ActionMode::Normalized);
    let err = CatEnv::new(robust).err().unwrap().to_string();
    assert!(
        err.contains("torso.mass_kg") && err.contains("high end"),
        "{err}"
    );
}

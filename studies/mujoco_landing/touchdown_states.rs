//! A committed robust policy's touch-downs, for landing them in MuJoCo:
//! 200 robust releases (`policies eval --preset robust --seed 12345`'s
//! first 200), each flown to touch-down by the policy in the directory the
//! first argument names (default `results/train_robust/policy`), on the
//! policy's own robot (with its landing gear, if it has one), or on the robot
//! of the model TOML the second argument names. With a third argument
//! `exact`, it flies the model's exact drop (the `paper` preset) once instead.
//! For each, a JSON object holds the release's own robot as MJCF (at 1 and
//! 2 N·m of servo stall torque), the exact
//! state at touch-down (the front torso's origin, rotation and velocities in
//! the world, the joint angles and rates) and rapier's verdict 1.0 s later
//! at 1 and 2 N·m, servos holding. `run.py --robust` lands them in MuJoCo.
//!
//! `cargo run --release -p studies --bin touchdown_states > studies/mujoco_landing/touchdown_states.json`
//! `cargo run --release -p studies --bin touchdown_states -- results/train_robust_gear/policy models/gear.toml > studies/mujoco_gear/touchdown_states.json`

use cat_env::dynamics::FRONT;
use cat_env::landing::{Landing, LandingConfig};
use cat_env::{ActionMode, EnvConfig, Preset};
use cat_policies::{run_episode, LearnedPolicy, RunOptions};
use rayon::prelude::*;
use std::path::Path;

const RELEASES: u64 = 200;
const SEED: u64 = 12345;

fn main() -> anyhow::Result<()> {
    let top = Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("the workspace");
    let dir = std::env::args()
        .nth(1)
        .unwrap_or("results/train_robust/policy".into());
    let policy = LearnedPolicy::load(&top.join(&dir))?;
    let model = match std::env::args().nth(2) {
        Some(path) => cat_env::RobotModel::load(&top.join(path))?,
        None => policy.meta.model,
    };
    let exact = std::env::args().nth(3).as_deref() == Some("exact");
    let (preset, releases) = match exact {
        true => (Preset::Paper, 1),
        false => (Preset::Robust, RELEASES),
    };
    let mut cfg = EnvConfig::for_preset(preset, model, ActionMode::ServoRates);
    cfg.control_hz = policy.meta.control_hz;
    cfg.max_time_s = policy.meta.max_time_s;
    let rows: Vec<anyhow::Result<serde_json::Value>> = (0..releases)
        .into_par_iter()
        .map(|i| {
            let seed = cat_env::vec_env::derive_seed(SEED, i);
            let ep = run_episode(&policy, &cfg, seed, RunOptions::default())?;
            let f = &ep.flight;
            anyhow::ensure!(f.touchdown().is_some(), "release {i} did not touch down");
            let model = ep.start.model;
            let rot = f.body_rotation(FRONT);
            let w = f.body_angular_velocity_world(FRONT);
            // The front torso's origin is the waist point O; its velocity
            // from its centre of mass's, H/2 along its axis.
            let offset = rot * nalgebra::Vector3::new(model.torso.length_m / 2.0, 0.0, 0.0);
            let v_origin = f.body_velocity_world(FRONT) - w.cross(&offset);
            let mut verdicts = Vec::new();
            for stall in [1.0, 2.0] {
                let landing = LandingConfig {
                    duration_s: 1.0,
                    stall_torque_nm: stall,
                    ..LandingConfig::default()
                };
                let r = Landing::start(f, landing)?.finish()?;
                verdicts.push(serde_json::json!({
                    "stall_torque_nm": stall,
                    "on_feet": r.on_feet,
                    "at_rest": r.at_rest,
                    "rest_tilt_deg": [r.rest_tilt_front_deg, r.rest_tilt_back_deg],
                }));
            }
            // The release's own robot, at each stall torque.
            let mut mjcf = serde_json::Map::new();
            for stall in [1.0, 2.0] {
                let mut description = cat_env::description::DescriptionConfig::default();
                description.landing.stall_torque_nm = stall;
                let provenance = format!("release {i} of the {preset} preset, seed {SEED}");
                let xml = cat_env::description::mjcf(&model, &description, &provenance)?;
                mjcf.insert(format!("{stall}"), xml.into());
            }
            let summary = f.summary();
            Ok(serde_json::json!({
                "release": i,
                "seed": seed,
                "mjcf": mjcf,
                "origin_m": f.waist_position().as_slice(),
                "rotation": (0..3).map(|r| (0..3).map(|c| rot[(r, c)]).collect::<Vec<_>>()).collect::<Vec<_>>(),
                "origin_velocity_m_s": v_origin.as_slice(),
                "angular_velocity_rad_s": w.as_slice(),
                "joints_rad": f.joint_angles(),
                "joint_rates_rad_s": f.joint_rates(),
                "touchdown_tilt_deg": [summary.tilt_front_deg, summary.tilt_back_deg],
                "rapier": verdicts,
            }))
        })
        .collect();
    let rows: Vec<serde_json::Value> = rows.into_iter().collect::<anyhow::Result<_>>()?;
    println!(
        "{}",
        serde_json::to_string(&serde_json::json!({
            "provenance": cat_policies::provenance(),
            "policy": dir,
            "releases": rows,
        }))?
    );
    Ok(())
}

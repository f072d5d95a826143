//! `policies animate`: one release of a policy, from release to rest, as a GIF.

use crate::flags::{
    bounded, episode_config, outputs_first, parse_policy, spec_file, AfterTouchDown, Common,
    LandingFlags, PolicySpec,
};
use anyhow::Result;
use cat_env::landing::{LandingConfig, LandingServos};
use cat_env::Preset;
use cat_policies::{run_episode, RunOptions};
use clap::Args;
use std::path::PathBuf;

/// Draw one release of a policy, from release to rest, as a GIF.
#[derive(Args)]
pub struct AnimateArgs {
    #[command(flatten)]
    spec: PolicySpec,
    /// Release preset: the model's exact release, or randomised ones.
    #[arg(long, value_enum, default_value_t = Preset::Paper)]
    preset: Preset,
    /// Seed of the release (as `eval --seed` for one episode).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// After touch-down: the animation ends there, or goes on through the rapier landing.
    #[arg(long, value_enum, default_value_t = AfterTouchDown::Rapier)]
    landing: AfterTouchDown,
    /// With --landing rapier: the servos hold the touch-down shape or follow the policy.
    #[arg(long, value_enum, default_value_t = LandingServos::Hold)]
    landing_servos: LandingServos,
    /// With --landing rapier: simulated time after touch-down, s.
    #[arg(long, default_value_t = 1.0)]
    landing_time: f64,
    /// With --landing rapier: the servos' stall torque at the servo shaft, N m.
    #[arg(long, default_value_t = LandingConfig::default().stall_torque_nm)]
    landing_stall_torque: f64,
    /// With --landing rapier: the natural frequency of rapier's contact
    /// spring, Hz (higher is a harder ground; docs/landing.md).
    #[arg(long, default_value_t = LandingConfig::default().contact_hz)]
    landing_contact_hz: f64,
    /// Frames per second of real time (GIF delays are whole 1/100 s: 25 and 50 are exact).
    #[arg(long, default_value_t = 25.0)]
    fps: f64,
    /// Frame width and height, pixels.
    #[arg(long, num_args = 2, value_names = ["W", "H"], default_values_t = [480, 600])]
    size: Vec<usize>,
    /// The GIF to write (atomically).
    #[arg(long)]
    out: PathBuf,
    #[command(flatten)]
    common: Common,
}

/// Fly the release traced, draw it, and write the GIF.
pub fn run(args: AnimateArgs) -> Result<()> {
    let AnimateArgs {
        spec,
        preset,
        seed,
        landing,
        landing_servos,
        landing_time,
        landing_stall_torque,
        landing_contact_hz,
        fps,
        size,
        out,
        common,
    } = args;
    outputs_first(
        &[("out", Some(&out))],
        &[
            ("policy", spec_file(&spec.policy)),
            ("model", common.model.as_deref()),
        ],
    )?;
    let landing = LandingFlags {
        after: landing,
        servos: landing_servos,
        time_s: landing_time,
        substeps: LandingConfig::default().substeps,
        stall_torque_nm: landing_stall_torque,
        friction: LandingConfig::default().friction,
        contact_hz: landing_contact_hz,
    }
    .config(true)?;
    bounded("fps", fps, 1.0, 100.0)?;
    let [width, height] = [size[0], size[1]];
    bounded("size W", width as f64, 16.0, 2048.0)?;
    bounded("size H", height as f64, 16.0, 2048.0)?;
    let given_model = common.model()?;
    let (policy, meta) = parse_policy(&spec, false, &given_model)?;
    let mut cfg = episode_config(&common, given_model, preset, meta.as_ref());
    cfg.landing = landing;
    let episode = run_episode(policy.as_ref(), &cfg, seed, RunOptions::TRACED)?;
    let anim = cat_policies::animate::AnimationConfig { width, height, fps };
    let frames = cat_policies::animate::keyframes(&episode, fps);
    let title = format!("{} ({preset}, seed {seed})", spec.policy);
    let bytes = cat_policies::animate::gif(&cfg.model, &frames, &title, &anim)?;
    cat_env::io::write_atomic(&out, &bytes)?;
    let o = &episode.outcome;
    let rest = o.landing.map_or(String::new(), |l| {
        format!(
            "; at rest {:.1}°/{:.1}° after {:.1} s, {}",
            l.rest_tilt_front_deg,
            l.rest_tilt_back_deg,
            l.duration_s,
            if l.on_feet {
                "on its feet"
            } else {
                "not on its feet"
            }
        )
    });
    eprintln!(
        "wrote {} ({} frames at {fps} fps): touch-down tilts {:.2}°/{:.2}°{rest}",
        out.display(),
        frames.len(),
        o.tilt_front_deg,
        o.tilt_back_deg
    );
    Ok(())
}

//! `policies animate`: an episode as a GIF, from release to rest.
//!
//! The frames are the env's picture ([`cat_env::render`]: six shaded
//! cylinders over the ground, a fixed camera) of the poses an [`Episode`]'s
//! traces hold, the flight's every 5 ms and the rapier landing's every step,
//! with the time, both tilts and the flip written over them. Encoded by the
//! `gif` crate, the file written whole.

use crate::evaluate::Episode;
use cat_env::metrics::{belly_normal, tilt_deg, FlipTracker};
use cat_env::render::{cylinders, render, BodyPoses, Camera};
use cat_env::RobotModel;
use plotters::prelude::*;

/// The frame size and rate of an animation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AnimationConfig {
    pub width: usize,
    pub height: usize,
    /// Frames per second of real time (one frame per `1/fps` s of the episode).
    pub fps: f64,
}

impl Default for AnimationConfig {
    fn default() -> Self {
        AnimationConfig {
            width: 480,
            height: 600,
            fps: 25.0,
        }
    }
}

/// One frame's content: the time since release and the bodies' poses.
#[derive(Debug, Clone, Copy)]
pub struct Keyframe {
    pub t_s: f64,
    pub poses: BodyPoses,
    /// In the rapier landing (after touch-down).
    pub landing: bool,
}

/// The poses of `episode` at `fps`, from release to its end: the latest
/// sample at or before each frame's time. The flight's trace needs
/// [`crate::evaluate::RunOptions::trace`], the landing's `record_trace`.
pub fn keyframes(episode: &Episode, fps: f64) -> Vec<Keyframe> {
    let touchdown = episode.outcome.touchdown_s.unwrap_or(f64::INFINITY);
    let mut samples: Vec<Keyframe> = episode
        .trace
        .iter()
        .map(|p| Keyframe {
            t_s: p.t_s,
            poses: p.poses,
            landing: false,
        })
        .collect();
    samples.extend(episode.landing_trace.iter().map(|s| Keyframe {
        t_s: touchdown + s.t_s,
        poses: s.poses,
        landing: true,
    }));
    let Some(end) = samples.last().map(|s| s.t_s) else {
        return Vec::new();
    };
    let frames = (end * fps).floor() as usize + 1;
    let mut out = Vec::with_capacity(frames);
    let mut k = 0;
    for f in 0..frames {
        let t = f as f64 / fps;
        while k + 1 < samples.len() && samples[k + 1].t_s <= t + 1e-9 {
            k += 1;
        }
        out.push(Keyframe {
            t_s: t,
            ..samples[k]
        });
    }
    // The last frame shows the end, however it falls between frames.
    if out.last().map(|f| f.t_s) < Some(end) {
        out.push(*samples.last().expect("not empty"));
    }
    out
}

/// Draw `frames` of robot `model` and encode them as a looping GIF.
pub fn gif(
    model: &RobotModel,
    frames: &[Keyframe],
    title: &str,
    cfg: &AnimationConfig,
) -> anyhow::Result<Vec<u8>> {
    anyhow::ensure!(
        !frames.is_empty(),
        "nothing to animate: the episode has no trace"
    );
    let (w, h) = (cfg.width, cfg.height);
    let mut flip = FlipTracker::new(&belly_normal(&frames[0].poses[0].1));
    let mut out = Vec::new();
    {
        let mut enc = gif::Encoder::new(&mut out, w as u16, h as u16, &[])?;
        enc.set_repeat(gif::Repeat::Infinite)?;
        for (i, f) in frames.iter().enumerate() {
            let mut rgb = render(&cylinders(model, &f.poses), &Camera::DROP, w, h);
            let front = belly_normal(&f.poses[0].1);
            flip.sample(&front);
            let tilts = [front, belly_normal(&f.poses[1].1)].map(|n| tilt_deg(&n));
            let lines = [
                title.to_string(),
                format!(
                    "t = {:.2} s{}",
                    f.t_s,
                    if f.landing { "  (landing)" } else { "" }
                ),
                format!(
                    "tilt front {:5.1} deg   back {:5.1} deg",
                    tilts[0], tilts[1]
                ),
                format!("flip {:5.1} deg", flip.flip_deg()),
            ];
            overlay(&mut rgb, w, h, &lines)?;
            let mut frame = gif::Frame::from_rgb_speed(w as u16, h as u16, &rgb, 10);
            // The last frame holds for a second, so the rest can be seen.
            let cs = if i + 1 == frames.len() {
                100
            } else {
                (100.0 / cfg.fps).round() as u16
            };
            frame.delay = cs.max(1);
            enc.write_frame(&frame)?;
        }
    }
    Ok(out)
}

fn overlay(rgb: &mut [u8], w: usize, h: usize, lines: &[String]) -> anyhow::Result<()> {
    let root = BitMapBackend::with_buffer(rgb, (w as u32, h as u32)).into_drawing_area();
    let style = ("sans-serif", 16).into_font().color(&BLACK.mix(0.85));
    // Bottom left, over the ground: the release is at the top of the frame.
    let top = h as i32 - 10 - 20 * lines.len() as i32;
    for (k, line) in lines.iter().enumerate() {
        root.draw(&Text::new(
            line.as_str(),
            (10, top + 20 * k as i32),
            style.clone(),
        ))
        .map_err(|e| anyhow::anyhow!("drawing the overlay: {e}"))?;
    }
    root.present()
        .map_err(|e| anyhow::anyhow!("drawing the overlay: {e}"))?;
    Ok(())
}

//! `policies animate`: an episode as a GIF, from release to rest, then the
//! 0.1 s around touch-down again in slow motion.
//!
//! The frames are the env's picture ([`cat_env::render`]: shaded cylinders
//! over a checkered ground, the landing gear's feet pushed in as the landing
//! pushes them) of the poses an [`Episode`]'s traces hold, the flight's every
//! 5 ms and the rapier landing's every step. The camera follows the robot,
//! framing it from release to rest; the time, both tilts and the flip are
//! written in a band above the picture, so they never cover the robot.
//! Encoded by the `gif` crate, the file written whole.

use crate::evaluate::Episode;
use cat_env::metrics::{belly_normal, tilt_deg, FlipTracker};
use cat_env::nalgebra::Vector3;
use cat_env::render::{cylinders_with_feet_in, render, BodyPoses, Camera};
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
    /// How far each foot of a landing gear is pushed in, m (fore left, fore
    /// right, hind left, hind right).
    pub foot_compression_m: [f64; 4],
    /// In the rapier landing (after touch-down).
    pub landing: bool,
    /// Part of the slow-motion replay, this many times slower than real time.
    pub slow_motion: Option<f64>,
}

/// How much slower than real time the replay of touch-down runs.
pub const SLOW_MOTION: f64 = 10.0;

/// The replay's span around touch-down: this long before it, s ...
const SLOW_BEFORE_S: f64 = 0.03;
/// ... and this long after it, s.
const SLOW_AFTER_S: f64 = 0.07;

/// Every sample of `episode`'s traces, in time order.
fn samples(episode: &Episode) -> Vec<Keyframe> {
    let touchdown = episode.outcome.touchdown_s.unwrap_or(f64::INFINITY);
    let mut samples: Vec<Keyframe> = episode
        .trace
        .iter()
        .map(|p| Keyframe {
            t_s: p.t_s,
            poses: p.poses,
            foot_compression_m: [0.0; 4],
            landing: false,
            slow_motion: None,
        })
        .collect();
    samples.extend(episode.landing_trace.iter().map(|s| Keyframe {
        t_s: touchdown + s.t_s,
        poses: s.poses,
        foot_compression_m: s.foot_compression_m,
        landing: true,
        slow_motion: None,
    }));
    samples
}

/// The latest sample at or before each of `times` (increasing), `slow` marking them.
fn sampled(
    samples: &[Keyframe],
    times: impl Iterator<Item = f64>,
    slow: Option<f64>,
) -> Vec<Keyframe> {
    let mut out = Vec::new();
    let mut k = 0;
    for t in times {
        while k + 1 < samples.len() && samples[k + 1].t_s <= t + 1e-9 {
            k += 1;
        }
        out.push(Keyframe {
            t_s: t,
            slow_motion: slow,
            ..samples[k]
        });
    }
    out
}

/// The poses of `episode` at `fps`, from release to its end (the latest
/// sample at or before each frame's time), then, if it touched down and
/// landed, the 0.1 s around touch-down [`SLOW_MOTION`] times slower. The
/// flight's trace needs [`crate::evaluate::RunOptions::trace`], the
/// landing's `record_trace`.
pub fn keyframes(episode: &Episode, fps: f64) -> Vec<Keyframe> {
    let samples = samples(episode);
    let Some(end) = samples.last().map(|s| s.t_s) else {
        return Vec::new();
    };
    let frames = (end * fps).floor() as usize + 1;
    let mut out = sampled(&samples, (0..frames).map(|f| f as f64 / fps), None);
    // The last frame shows the end, however it falls between frames.
    if out.last().map(|f| f.t_s) < Some(end) {
        out.push(*samples.last().expect("not empty"));
    }
    if let (Some(td), false) = (
        episode.outcome.touchdown_s,
        episode.landing_trace.is_empty(),
    ) {
        let (from, to) = ((td - SLOW_BEFORE_S).max(0.0), (td + SLOW_AFTER_S).min(end));
        let step = 1.0 / (fps * SLOW_MOTION);
        let n = ((to - from) / step).floor() as usize + 1;
        out.extend(sampled(
            &samples,
            (0..n).map(|k| from + k as f64 * step),
            Some(SLOW_MOTION),
        ));
    }
    out
}

/// The camera for a frame: it looks at the robot's middle (the mean of the
/// torso halves' centres) from 1.6 m off, across the long axis and a little
/// along it, its eye never below 0.3 m, so the robot fills about a third of
/// the frame and the ground comes into view as it nears.
pub fn follow(poses: &BodyPoses) -> Camera {
    let middle = 0.5 * (poses[0].0 + poses[1].0);
    let target = Vector3::new(middle.x, middle.y, middle.z.max(0.12));
    let eye = target + Vector3::new(0.55, -1.5, 0.35);
    Camera {
        eye: Vector3::new(eye.x, eye.y, eye.z.max(0.3)),
        target,
        fov_deg: 32.0,
    }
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
    let line = line_px(h);
    let band = CAPTION_LINES * line + line / 2;
    let mut flip = FlipTracker::new(&belly_normal(&frames[0].poses[0].1));
    let mut out = Vec::new();
    {
        let mut enc = gif::Encoder::new(&mut out, w as u16, h as u16, &[])?;
        enc.set_repeat(gif::Repeat::Infinite)?;
        for (i, f) in frames.iter().enumerate() {
            let robot = cylinders_with_feet_in(model, &f.poses, &f.foot_compression_m);
            let picture = render(&robot, &follow(&f.poses), w, h - band);
            let mut rgb = vec![255u8; 3 * w * band];
            rgb.extend_from_slice(&picture);
            let front = belly_normal(&f.poses[0].1);
            if f.slow_motion.is_none() {
                flip.sample(&front);
            }
            let tilts = [front, belly_normal(&f.poses[1].1)].map(|n| tilt_deg(&n));
            let stroke_cm = 100.0 * f.foot_compression_m.iter().fold(0.0f64, |a, &b| a.max(b));
            let lines = [
                title.to_string(),
                format!(
                    "t = {:.3} s{}{}",
                    f.t_s,
                    if f.landing { "  (landing)" } else { "" },
                    match f.slow_motion {
                        Some(x) => format!("  slow motion, {x}x"),
                        None => String::new(),
                    }
                ),
                format!(
                    "tilt front {:5.1} deg   back {:5.1} deg",
                    tilts[0], tilts[1]
                ),
                match model.gear {
                    Some(_) => format!(
                        "flip {:5.1} deg   feet pushed in {stroke_cm:4.1} cm",
                        flip.flip_deg()
                    ),
                    None => format!("flip {:5.1} deg", flip.flip_deg()),
                },
            ];
            overlay(&mut rgb, w, h, line, &lines)?;
            let mut frame = gif::Frame::from_rgb_speed(w as u16, h as u16, &rgb, 10);
            // The rest, and the replay's end, hold for a second.
            let last_of_run = frames
                .get(i + 1)
                .is_none_or(|n| n.slow_motion != f.slow_motion);
            let cs = if last_of_run {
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

/// Lines of the caption band.
const CAPTION_LINES: usize = 4;

/// Height of a caption line in a frame `h` pixels high: 20 at 600, less in
/// a smaller frame, so the band keeps under a sixth of it.
fn line_px(h: usize) -> usize {
    (h / 30).clamp(4, 20)
}

/// Write `lines` into the caption band at the top of the frame, `line_px` apart.
fn overlay(
    rgb: &mut [u8],
    w: usize,
    h: usize,
    line_px: usize,
    lines: &[String],
) -> anyhow::Result<()> {
    let root = BitMapBackend::with_buffer(rgb, (w as u32, h as u32)).into_drawing_area();
    let style = ("sans-serif", (line_px * 4 / 5) as u32)
        .into_font()
        .color(&BLACK.mix(0.85));
    for (k, line) in lines.iter().take(CAPTION_LINES).enumerate() {
        root.draw(&Text::new(
            line.as_str(),
            (line_px as i32 / 2, (line_px / 4 + line_px * k) as i32),
            style.clone(),
        ))
        .map_err(|e| anyhow::anyhow!("drawing the overlay: {e}"))?;
    }
    root.present()
        .map_err(|e| anyhow::anyhow!("drawing the overlay: {e}"))?;
    Ok(())
}

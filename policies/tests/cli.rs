//! `policies` refuses what would silently give a wrong result, and says what
//! it assumes.

mod common;

use cat_env::Preset;
use common::checkpoint;
use std::path::Path;
use std::process::Command;

fn policies(args: &[&str]) -> (bool, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_policies"))
        .args(args)
        .output()
        .unwrap();
    (
        o.status.success(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

#[test]
fn a_robust_policy_is_not_exported_as_one_episode_of_itself_unless_asked() {
    let dir = tempfile::tempdir().unwrap();
    let ck = dir.path().join("robust");
    checkpoint(&ck, Preset::Robust);
    let ck = ck.to_str().unwrap();
    let out = dir.path().join("t.csv");
    let out = out.to_str().unwrap();
    for format in ["csv", "c", "json"] {
        let (ok, err) = policies(&["export", "--policy", ck, "--format", format, "--out", out]);
        assert!(
            !ok && err.contains("c-net") && err.contains("--open-loop"),
            "{err}"
        );
    }
    assert!(!Path::new(out).exists());
    let (ok, err) = policies(&[
        "export",
        "--policy",
        ck,
        "--format",
        "csv",
        "--open-loop",
        "--out",
        out,
    ]);
    assert!(ok && Path::new(out).is_file(), "{err}");
    let (ok, err) = policies(&["export", "--policy", ck, "--format", "c-net", "--out", out]);
    assert!(ok, "{err}");
    // A policy of the exact drop exports its table as it is.
    let paper = dir.path().join("paper");
    checkpoint(&paper, Preset::Paper);
    let (ok, err) = policies(&[
        "export",
        "--policy",
        paper.to_str().unwrap(),
        "--format",
        "csv",
        "--out",
        out,
    ]);
    assert!(ok, "{err}");
}

#[test]
fn what_would_fly_another_robot_or_schedule_than_asked_is_refused_or_said() {
    let (ok, err) = policies(&["eval", "--beta", "91"]);
    assert!(
        !ok && err.contains("--beta = 91") && err.contains("[0, 90]"),
        "{err}"
    );
    let (ok, err) = policies(&["eval", "--beta", "-10"]);
    assert!(!ok && err.contains("--beta = -10"), "{err}");
    let dir = tempfile::tempdir().unwrap();
    let table = dir.path().join("t.csv");
    std::fs::write(
        &table,
        "t_s,servo2,servo3,servo5,servo7,servo9\n0.1,0,0,1e300,0,0\n",
    )
    .unwrap();
    let spec = format!("table:{}", table.display());
    let (ok, err) = policies(&["eval", "--policy", &spec]);
    assert!(ok, "{err}");
    assert!(
        err.contains("first row is at t_s = 0.1") && err.contains("held to ±15"),
        "{err}"
    );
    // A policy evaluated on another preset than its own is told so.
    let ck = dir.path().join("robust");
    checkpoint(&ck, Preset::Robust);
    let (ok, err) = policies(&["eval", "--policy", ck.to_str().unwrap()]);
    assert!(
        ok && err.contains("trained on the `robust` preset"),
        "{err}"
    );
}

#[test]
fn every_write_that_fails_names_its_path() {
    let (ok, err) = policies(&["eval", "--episodes", "2", "--histogram", "/dev/full"]);
    assert!(
        !ok && err.contains("--histogram: /dev/full: not a regular file"),
        "{err}"
    );
    let (ok, err) = policies(&["eval", "--episodes", "2", "--csv", "/dev/full"]);
    assert!(
        !ok && err.contains("/dev/full: not a regular file"),
        "{err}"
    );
    let (ok, err) = policies(&["eval", "--episodes", "2", "--csv", "/nonexistent-dir/x.csv"]);
    assert!(
        !ok && err.contains("/nonexistent-dir: no such folder"),
        "{err}"
    );
}

#[test]
fn many_landings_are_counted_by_outcome_deterministically_and_in_the_csv() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("eps.csv");
    let run = |torque: &str| {
        let o = Command::new(env!("CARGO_BIN_EXE_policies"))
            .args([
                "eval",
                "--episodes",
                "6",
                "--preset",
                "robust",
                "--landing",
                "rapier",
            ])
            .args([
                "--landing-time",
                "0.2",
                "--landing-stall-torque",
                torque,
                "--json",
            ])
            .arg("--csv")
            .arg(&csv)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let mut v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        // The wall time is the one figure a rerun may change.
        let wall = v.as_object_mut().unwrap().remove("wall_s").unwrap();
        assert!(wall.as_f64().unwrap() > 0.0, "{wall}");
        assert!(v["threads"].as_u64().unwrap() >= 1);
        v
    };
    let a = run("1");
    assert_eq!(a, run("1"), "the same releases, the same landings");
    let l = &a["landing"];
    let rate = l["on_feet_rate"].as_f64().unwrap();
    assert!((0.0..=1.0).contains(&rate), "{l}");
    let f = &l["failures"];
    let failed: u64 = [
        "still_moving",
        "on_its_back",
        "on_its_side",
        "no_touchdown",
        "diverged",
    ]
    .iter()
    .map(|k| f[k].as_u64().unwrap())
    .sum();
    assert_eq!(failed as f64 + (rate * 6.0).round(), 6.0, "{l}");
    assert!(l["peak_force_n"]["mean"].as_f64().unwrap() > 100.0, "{l}");
    // The landing's columns end every CSV row.
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap();
    assert!(header.ends_with(",on_feet,at_rest,rest_tilt_front_deg,rest_tilt_back_deg,peak_force_n,energy_after_touchdown_j,diverged"));
    let width = header.split(',').count();
    assert_eq!(lines.filter(|r| r.split(',').count() == width).count(), 6);
    // Twice the servo torque is another landing.
    assert_ne!(run("2")["landing"], a["landing"]);
}

/// The GIF's frames, decoded: (count, total delay in 1/100 s, first, last).
fn gif_frames(path: &Path) -> (usize, u32, Vec<u8>, Vec<u8>) {
    let mut opts = gif::DecodeOptions::new();
    opts.set_color_output(gif::ColorOutput::RGBA);
    let mut d = opts.read_info(std::fs::File::open(path).unwrap()).unwrap();
    let (mut n, mut delay, mut first, mut last) = (0, 0u32, Vec::new(), Vec::new());
    while let Some(f) = d.read_next_frame().unwrap() {
        if n == 0 {
            first = f.buffer.to_vec();
        }
        last = f.buffer.to_vec();
        delay += u32::from(f.delay);
        n += 1;
    }
    (n, delay, first, last)
}

#[test]
fn animate_draws_release_to_rest_at_25_frames_a_second() {
    let dir = tempfile::tempdir().unwrap();
    let flight = dir.path().join("flight.gif");
    let (ok, err) = policies(&[
        "animate",
        "--landing",
        "none",
        "--size",
        "48",
        "60",
        "--out",
        flight.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    // The exact drop touches down at 0.62 s: frames at 0, 0.04, ... 0.60 and the touch-down.
    let (n, delay, first, last) = gif_frames(&flight);
    assert_eq!(n, 17, "{err}");
    assert_eq!(delay, 16 * 4 + 100, "4/100 s a frame, the last held 1 s");
    assert_ne!(first, last, "the robot moved");
    let landed = dir.path().join("landed.gif");
    let (ok, err) = policies(&[
        "animate",
        "--landing-time",
        "0.5",
        "--size",
        "48",
        "60",
        "--out",
        landed.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    assert!(err.contains("at rest"), "{err}");
    // Half a second more at 25 fps, then the 0.1 s around touch-down ten
    // times slower: 25 frames more.
    let (landed_frames, landed_delay, ..) = gif_frames(&landed);
    assert!(landed_frames >= n + 12 + 25, "{landed_frames} frames");
    assert!(
        landed_delay >= delay + 12 * 4 + 24 * 4 + 100,
        "{landed_delay}"
    );
    let (ok, err) = policies(&["animate", "--fps", "0", "--out", "x.gif"]);
    assert!(!ok && err.contains("fps"), "{err}");
}

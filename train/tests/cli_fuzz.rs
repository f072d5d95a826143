//! Every numeric flag of `train`, given NaN, infinities, zero, negative and
//! huge values: each run ends by itself within seconds, with a result or a
//! clear error, never a panic.

mod common;

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const VALUES: [&str; 7] = [
    "NaN",
    "inf",
    "-inf",
    "0",
    "-1",
    "1e300",
    "99999999999999999999",
];

const FLAGS: [&str; 35] = [
    "envs",
    "threads",
    "seed",
    "checkpoint-every",
    "eval-episodes",
    "precise-tolerance",
    "precise-scale",
    "precise-weight",
    "success-tilt",
    "still-weight",
    "total-steps",
    "num-steps",
    "learning-rate",
    "gamma",
    "gae-lambda",
    "num-minibatches",
    "update-epochs",
    "clip-coef",
    "ent-coef",
    "bound-coef",
    "vf-coef",
    "max-grad-norm",
    "target-kl",
    "hidden",
    "critic-hidden",
    "init-log-std",
    "obs-clip",
    "adam-eps",
    "energy-weight-start",
    "energy-weight-end",
    "ready-weight-start",
    "ready-weight-end",
    "ready-ramp",
    "spread-ramp",
    "anneal-lr",
];

/// `train` with `extra` flags and `--flag v`: it ends within 30 s, and a
/// failure says why.
fn ends_with_a_result_or_an_error(extra: &[String], flag: &str, v: &str, out: &std::path::Path) {
    // A valid value trains 2 updates of 128 steps: a second or so.
    let mut child = Command::new(env!("CARGO_BIN_EXE_train"))
        .args(["--quiet", "--total-steps", "256", "--num-steps", "64"])
        .args(["--eval-episodes", "2", "--threads", "1", "--envs", "2"])
        .args(extra)
        .args([format!("--{flag}"), v.to_string()])
        .arg("--out")
        .arg(out)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if t0.elapsed() > Duration::from_secs(30) {
            child.kill().unwrap();
            panic!("`train --{flag} {v}` was still running after 30 s");
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let mut err = String::new();
    std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut err).unwrap();
    assert!(
        !err.contains("panicked") && status.code() != Some(101),
        "`train --{flag} {v}` panicked: {err}"
    );
    assert!(
        status.success() || err.contains("error"),
        "`train --{flag} {v}` failed without saying why: {err}"
    );
}

#[test]
fn numeric_flags_never_panic_or_hang() {
    let dir = tempfile::tempdir().unwrap();
    for (k, flag) in FLAGS.iter().enumerate() {
        for (m, v) in VALUES.iter().enumerate() {
            let out = dir.path().join(format!("run-{k}-{m}"));
            ends_with_a_result_or_an_error(&[], flag, v, &out);
        }
    }
}

#[test]
fn imitation_flags_never_panic_or_hang() {
    let dir = tempfile::tempdir().unwrap();
    let tables = common::tables_dir(dir.path());
    let extra = vec![
        "--preset".into(),
        "robust".into(),
        "--imitate".into(),
        tables.display().to_string(),
    ];
    for (k, flag) in ["imitate-epochs", "imitate-coef"].iter().enumerate() {
        for (m, v) in VALUES.iter().enumerate() {
            let out = dir.path().join(format!("run-{k}-{m}"));
            ends_with_a_result_or_an_error(&extra, flag, v, &out);
        }
    }
}

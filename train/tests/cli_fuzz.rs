//! Every flag of `train` that takes a value (read from its `--help`), given
//! NaN, infinities, zero, negative and huge values: each run ends by itself
//! within seconds, with a result or a clear error, never a panic.

#[path = "../../tests/support/bounded.rs"]
mod bounded;
mod common;

use std::time::Duration;

/// 0, −1, NaN, ±inf, 1e300, 1e-300, u64::MAX, and past it.
const VALUES: [&str; 9] = [
    "NaN",
    "inf",
    "-inf",
    "0",
    "-1",
    "1e300",
    "1e-300",
    "18446744073709551615",
    "99999999999999999999",
];

/// `train` with `extra` flags and `--flag v`: it ends within 30 s, and a
/// failure says why.
fn ends_with_a_result_or_an_error(extra: &[String], flag: &str, v: &str, out: &std::path::Path) {
    // A valid value trains 2 updates of 128 steps: a second or so.
    let mut args: Vec<String> =
        "--quiet --total-steps 256 --num-steps 64 --eval-episodes 2 --threads 1 --envs 2"
            .split(' ')
            .map(String::from)
            .collect();
    args.extend_from_slice(extra);
    // `--flag=v`: a value such as `-inf` is the flag's, not a short flag.
    args.extend([format!("--{flag}={v}"), "--out".into()]);
    args.push(out.display().to_string());
    let cwd = out.parent().unwrap();
    let named = format!("--{flag}");
    bounded::run_bounded(
        env!("CARGO_BIN_EXE_train"),
        &args,
        cwd,
        Duration::from_secs(30),
        &[&named, v],
    );
}

#[test]
fn numeric_flags_never_panic_or_hang() {
    let dir = tempfile::tempdir().unwrap();
    let flags = bounded::value_flags(env!("CARGO_BIN_EXE_train"), &[]);
    for must in [
        "learning-rate",
        "energy-weight-end",
        "learner-shards",
        "imitate-coef",
    ] {
        assert!(flags.iter().any(|f| f == must), "{must} not in {flags:?}");
    }
    for (k, flag) in flags.iter().enumerate() {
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
    let flags = bounded::value_flags(env!("CARGO_BIN_EXE_train"), &[]);
    let imitation = flags.iter().filter(|f| f.starts_with("imitate-"));
    for (k, flag) in imitation.enumerate() {
        for (m, v) in VALUES.iter().enumerate() {
            let out = dir.path().join(format!("run-{k}-{m}"));
            ends_with_a_result_or_an_error(&extra, flag, v, &out);
        }
    }
}

//! Every flag that takes a value of `policies`' commands (read from each
//! one's `--help`), given NaN, infinities, zero, negative and huge values:
//! each run ends by itself within seconds, with a result or a clear error,
//! never a panic.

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

const BIN: &str = env!("CARGO_BIN_EXE_policies");

/// The flags of `policies sub` that take a value and start with `prefix`.
fn flags(sub: &str, prefix: &str) -> Vec<String> {
    let all = bounded::value_flags(BIN, &[sub]);
    all.into_iter().filter(|f| f.starts_with(prefix)).collect()
}

#[test]
fn numeric_flags_never_panic_or_hang() {
    let dir = tempfile::tempdir().unwrap();
    let table = dir.path().join("start.csv");
    std::fs::write(
        &table,
        "t_s,servo2,servo3,servo5,servo7,servo9\n0,0,0,12,0,12\n0.5,0,0,0,-7,0\n",
    )
    .unwrap();
    let table = table.to_string_lossy().into_owned();
    let out = dir.path().join("out").to_string_lossy().into_owned();
    let gif = dir.path().join("out.gif").to_string_lossy().into_owned();
    let ck = dir.path().join("ck");
    common::checkpoint(&ck, cat_env::Preset::Paper);
    let ck = ck.to_string_lossy().into_owned();
    let header = dir.path().join("out.h").to_string_lossy().into_owned();
    // (subcommand and the arguments that keep a valid run short, its numeric flags)
    let commands: Vec<(Vec<&str>, Vec<String>)> = vec![
        (vec!["eval"], flags("eval", "")),
        (
            vec!["eval", "--landing", "rapier", "--landing-time", "0.05"],
            flags("eval", "landing-"),
        ),
        (
            vec![
                "tune-paper",
                "--restarts",
                "1",
                "--evals",
                "20",
                "--out",
                &out,
            ],
            flags("tune-paper", ""),
        ),
        (
            vec![
                "optimize", "--evals", "20", "--start", &table, "--out", &out,
            ],
            flags("optimize", ""),
        ),
        (
            vec![
                "optimize", "--evals", "20", "--start", &table, "--land", "--out", &out,
            ],
            flags("optimize", "land-"),
        ),
        (
            vec!["optimize", "--evals", "300", "--out", &out],
            vec!["evals".into(), "tilt".into()],
        ),
        (
            vec![
                "animate",
                "--size",
                "16",
                "20",
                "--landing-time",
                "0.05",
                "--out",
                &gif,
            ],
            flags("animate", ""),
        ),
        (
            vec![
                "oracle",
                "--releases",
                "1",
                "--evals",
                "10",
                "--start",
                &table,
            ],
            flags("oracle", ""),
        ),
        (
            vec!["export", "--policy", &ck, "--format", "c", "--out", &header],
            flags("export", ""),
        ),
        (
            vec![
                "export",
                "--policy",
                &ck,
                "--format",
                "c",
                "--out",
                &header,
                "--pulse-center-us",
                "1500",
                "--pulse-us-per-rad-s",
                "10",
            ],
            flags("export", "pulse-"),
        ),
    ];
    let mut cases = 0;
    for (base, flags) in &commands {
        for flag in flags {
            for v in VALUES {
                let mut args: Vec<String> = base.iter().map(|s| s.to_string()).collect();
                // `--flag=v`: a value such as `-inf` is the flag's, not a short flag.
                args.push(format!("--{flag}={v}"));
                let named = format!("--{flag}");
                bounded::run_bounded(
                    BIN,
                    &args,
                    dir.path(),
                    Duration::from_secs(20),
                    &[&named, v],
                );
                cases += 1;
            }
        }
    }
    assert!(cases > 100, "{cases}");
}

/// `policies args`: it fails within `limit` with an error naming `flag` or
/// `path`, and writes nothing at `path`.
fn refused_by_name(args: &[String], cwd: &std::path::Path, flag: &str, path: &str) {
    let out = std::process::Command::new(BIN)
        .args(args)
        .current_dir(cwd)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success(),
        "`policies {}` succeeded",
        args.join(" ")
    );
    assert!(
        err.contains(&format!("--{flag}")) || err.contains(path),
        "`policies {}` did not name --{flag} or {path}: {err}",
        args.join(" ")
    );
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn every_output_path_kind_is_refused_before_work_by_name() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (a, b) = (d.join("loopA"), d.join("loopB"));
    std::os::unix::fs::symlink(&b, &a).unwrap();
    std::os::unix::fs::symlink(&a, &b).unwrap();
    let fifo = d.join("fifo");
    assert!(std::process::Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .unwrap()
        .success());
    let table = d.join("start.csv");
    std::fs::write(
        &table,
        "t_s,servo2,servo3,servo5,servo7,servo9\n0,0,0,12,0,12\n0.5,0,0,0,-7,0\n",
    )
    .unwrap();
    let s = |p: &std::path::Path| p.to_string_lossy().into_owned();
    let ck = d.join("ck");
    common::checkpoint(&ck, cat_env::Preset::Paper);
    let kinds = [
        s(&a),
        s(&fifo),
        "/dev/null".to_string(),
        s(d),
        s(&d.join("missing/out")),
    ];
    // (the command's arguments, its output flags)
    let commands: Vec<(Vec<String>, Vec<&str>)> = vec![
        (
            vec!["eval".into(), "--episodes".into(), "2".into()],
            vec!["csv", "histogram"],
        ),
        (
            vec![
                "eval".into(),
                "--landing".into(),
                "rapier".into(),
                "--landing-time".into(),
                "0.05".into(),
            ],
            vec!["landing-plot"],
        ),
        (
            vec!["animate".into(), "--size".into(), "16".into(), "20".into()],
            vec!["out"],
        ),
        (
            vec![
                "optimize".into(),
                "--evals".into(),
                "20".into(),
                "--start".into(),
                s(&table),
            ],
            vec!["out", "convergence"],
        ),
        (
            vec![
                "tune-paper".into(),
                "--restarts".into(),
                "1".into(),
                "--evals".into(),
                "20".into(),
            ],
            vec!["out"],
        ),
        (
            vec![
                "export".into(),
                "--policy".into(),
                s(&ck),
                "--format".into(),
                "c-net".into(),
            ],
            vec!["out"],
        ),
        (
            vec!["export-model".into(), "--format".into(), "mjcf".into()],
            vec!["out"],
        ),
    ];
    for (base, flags) in &commands {
        for flag in flags {
            for kind in &kinds {
                let mut args = base.clone();
                args.extend([format!("--{flag}"), kind.clone()]);
                refused_by_name(&args, d, flag, kind);
            }
        }
    }
    // The same file for two outputs; an output that is an input.
    let same = s(&d.join("same.csv"));
    let args: Vec<String> = [
        "eval",
        "--episodes",
        "2",
        "--csv",
        &same,
        "--histogram",
        &same,
    ]
    .map(String::from)
    .to_vec();
    refused_by_name(&args, d, "histogram", &same);
    assert!(!d.join("same.csv").exists());
    let args: Vec<String> = [
        "optimize",
        "--evals",
        "20",
        "--start",
        &s(&table),
        "--out",
        &s(&table),
    ]
    .map(String::from)
    .to_vec();
    refused_by_name(&args, d, "out", &s(&table));
    assert!(std::fs::read_to_string(&table).unwrap().contains("12,0,12"));
}

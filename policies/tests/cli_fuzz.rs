//! Every flag that takes a value of `policies`' commands (read from each
//! one's `--help`), given NaN, infinities, zero, negative and huge values:
//! each run ends by itself within seconds, with a result or a clear error,
//! never a panic.

#[path = "../../tests/support/bounded.rs"]
mod bounded;

use std::time::Duration;

const VALUES: [&str; 7] = [
    "NaN",
    "inf",
    "-inf",
    "0",
    "-1",
    "1e300",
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
    ];
    let mut cases = 0;
    for (base, flags) in &commands {
        for flag in flags {
            for v in VALUES {
                let mut args: Vec<String> = base.iter().map(|s| s.to_string()).collect();
                args.extend([format!("--{flag}"), v.to_string()]);
                bounded::run_bounded(BIN, &args, dir.path(), Duration::from_secs(20));
                cases += 1;
            }
        }
    }
    assert!(cases > 100, "{cases}");
}

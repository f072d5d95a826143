//! A command-line run that must end by itself: shared by the packages'
//! `tests/cli_fuzz.rs`, each of which includes this file as a module
//! (`#[path]`), since the packages share no test crate.

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Run the binary `bin` with `args` in the folder `cwd`; panics unless it
/// ended within `limit`, without panicking, with success or an error that
/// says so; given `names`, the error must hold one of them (the flag at
/// fault, or the value or path it was given).
pub fn run_bounded(
    bin: &str,
    args: &[String],
    cwd: &std::path::Path,
    limit: Duration,
    names: &[&str],
) {
    let name = std::path::Path::new(bin)
        .file_stem()
        .map_or_else(|| bin.into(), |s| s.to_string_lossy());
    let shown = format!("`{name} {}`", args.join(" "));
    let mut child = Command::new(bin)
        .args(args)
        .current_dir(cwd)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if t0.elapsed() > limit {
            child.kill().unwrap();
            panic!("{shown} was still running after {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let mut err = String::new();
    std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut err).unwrap();
    assert!(
        !err.contains("panicked") && status.code() != Some(101),
        "{shown} panicked: {err}"
    );
    assert!(
        status.success() || err.contains("error"),
        "{shown} failed without saying why: {err}"
    );
    assert!(
        status.success() || names.is_empty() || names.iter().any(|n| err.contains(n)),
        "{shown} failed without naming any of {names:?}: {err}"
    );
}

/// The long flags that take a value in `bin sub --help`, as clap prints
/// them (`--name <VALUE>`): the command's own definition, so a flag added
/// to it is fuzzed without anyone listing it.
pub fn value_flags(bin: &str, sub: &[&str]) -> Vec<String> {
    let out = Command::new(bin).args(sub).arg("--help").output().unwrap();
    assert!(
        out.status.success(),
        "`{bin} {} --help` failed",
        sub.join(" ")
    );
    let help = String::from_utf8(out.stdout).unwrap();
    let mut flags = Vec::new();
    for line in help.lines().map(str::trim_start) {
        if !line.starts_with('-') {
            continue;
        }
        let Some(at) = line.find("--") else { continue };
        let rest = &line[at + 2..];
        let name: String = rest
            .chars()
            .take_while(|c| c.is_ascii_alphanumeric() || *c == '-')
            .collect();
        if rest[name.len()..].starts_with(" <") && name != "help" {
            flags.push(name);
        }
    }
    assert!(!flags.is_empty(), "no value flags in `{bin} --help`");
    flags
}

//! The repository's own order: `results/README.md` names every committed
//! artefact, and no file under `results/` or `studies/` is a byte-for-byte
//! copy of another.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).to_path_buf()
}

/// The backticked paths of the manifest table's first column, each
/// expanded: `a.csv`, `.json` is `a.csv` and `a.json`.
fn listed(manifest: &str) -> Vec<String> {
    let mut paths = Vec::new();
    for line in manifest.lines().filter(|l| l.starts_with("| `")) {
        let first = line.split('|').nth(1).unwrap_or("");
        let mut stem = String::new();
        for part in first.split('`').skip(1).step_by(2) {
            let path = match part.strip_prefix('.') {
                Some(ext) if !stem.is_empty() => format!("{stem}.{ext}"),
                _ => part.to_string(),
            };
            if let Some((s, _)) = path.rsplit_once('.') {
                stem = s.to_string();
            }
            paths.push(path);
        }
    }
    paths
}

#[test]
fn every_result_is_listed_in_the_manifest_and_every_listed_path_exists() {
    let results = root().join("results");
    let manifest = std::fs::read_to_string(results.join("README.md")).unwrap();
    let paths = listed(&manifest);
    assert!(paths.len() > 10, "{paths:?}");
    for p in &paths {
        assert!(
            results.join(p).exists(),
            "results/README.md lists {p}, which is not there"
        );
    }
    for entry in std::fs::read_dir(&results).unwrap() {
        let name = entry.unwrap().file_name().to_string_lossy().into_owned();
        if name == "README.md" {
            continue;
        }
        let covered = paths
            .iter()
            .any(|p| p.trim_end_matches('/') == name || p.starts_with(&format!("{name}/")));
        assert!(covered, "results/{name} is not in results/README.md");
    }
}

#[test]
fn the_manifest_reader_expands_a_shared_stem() {
    let paths = listed("| `a.csv`, `.json`; `b/c.h`, `d.h` | x |\n| other |\n");
    assert_eq!(paths, ["a.csv", "a.json", "b/c.h", "d.h"]);
}

fn files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            files(&path, out);
        } else {
            out.push(path);
        }
    }
}

#[test]
fn no_committed_result_is_a_copy_of_another() {
    let mut all = Vec::new();
    for dir in ["results", "studies"] {
        files(&root().join(dir), &mut all);
    }
    let mut seen: HashMap<Vec<u8>, PathBuf> = HashMap::new();
    for path in all {
        if path.extension().is_some_and(|e| e == "rs" || e == "toml") {
            continue;
        }
        let bytes = std::fs::read(&path).unwrap();
        if let Some(first) = seen.get(&bytes) {
            panic!("{} is a copy of {}", path.display(), first.display());
        }
        seen.insert(bytes, path);
    }
}

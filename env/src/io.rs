//! Writing files whole.
//!
//! [`write_atomic`] writes a temporary file beside the target, syncs it and
//! renames it over the target, so a reader never sees a half-written file.
//! What it will and will not replace:
//! * a symlink is written **through**: the file it points to is replaced, the
//!   link stays;
//! * anything that is not a regular file (a device such as `/dev/null`, a
//!   folder, a FIFO, a socket) is refused, never replaced;
//! * an existing file keeps its permissions (a 600 file stays 600);
//! * a missing folder is an error: nothing is created unasked;
//! * a chain of more than [`MAX_LINKS`] symlinks (a loop) is an error.
//!
//! [`check_outputs`] refuses, before any work starts, what `write_atomic`
//! would refuse at the end, and outputs that collide: the same file given
//! twice, or an output that is one of the command's own inputs.
//!
//! Every error names the path (and, from `check_outputs`, the flag).

use std::io::Write;
use std::path::{Path, PathBuf};

/// An I/O error that names its path.
fn at(path: &Path, e: impl std::fmt::Display, kind: std::io::ErrorKind) -> std::io::Error {
    std::io::Error::new(kind, format!("{}: {e}", path.display()))
}

/// `e`, naming `path`.
fn named(path: &Path, e: std::io::Error) -> std::io::Error {
    let kind = e.kind();
    at(path, e, kind)
}

/// The most symlinks followed from one path, as Linux's own limit.
pub const MAX_LINKS: usize = 40;

/// Where a write to `path` lands: `path`, or the file its symlinks point to.
fn resolve(path: &Path) -> std::io::Result<PathBuf> {
    let mut at_now = path.to_path_buf();
    for _ in 0..=MAX_LINKS {
        match std::fs::symlink_metadata(&at_now) {
            Ok(m) if m.file_type().is_symlink() => {
                let target = std::fs::read_link(&at_now).map_err(|e| named(&at_now, e))?;
                at_now = match target.is_absolute() {
                    true => target,
                    false => at_now.parent().unwrap_or(Path::new(".")).join(target),
                };
            }
            _ => return Ok(at_now),
        }
    }
    Err(at(
        path,
        format!("more than {MAX_LINKS} symbolic links (a loop?)"),
        std::io::ErrorKind::InvalidInput,
    ))
}

/// The file a write to `path` replaces, as one name for comparisons: its
/// links followed, its folder made canonical.
fn identity(path: &Path) -> std::io::Result<PathBuf> {
    let target = resolve(path)?;
    let dir = target
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let dir = dir
        .canonicalize()
        .map_err(|_| at(dir, "no such folder", std::io::ErrorKind::NotFound))?;
    Ok(match target.file_name() {
        Some(name) => dir.join(name),
        None => dir,
    })
}

/// Refuse `path` as an output now if [`write_atomic`] would refuse it at
/// the end: a symlink loop, a missing folder, or something that is not a
/// regular file (a folder, a FIFO, a device, a socket).
pub fn check_output(path: &Path) -> std::io::Result<()> {
    let target = identity(path)?;
    match std::fs::metadata(&target) {
        Ok(m) if !m.is_file() => Err(at(
            path,
            "not a regular file (a device, folder or pipe): refusing to replace it",
            std::io::ErrorKind::InvalidInput,
        )),
        Ok(_) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(named(path, e)),
    }
}

/// A command's outputs and inputs, checked before its work: each output as
/// [`check_output`] checks it, no file given for two outputs, and no output
/// that is one of the inputs. Each pair is (the flag, the path); the error
/// names the flags and the path.
pub fn check_outputs(outputs: &[(&str, &Path)], inputs: &[(&str, &Path)]) -> std::io::Result<()> {
    let mut seen: Vec<(&str, PathBuf)> = Vec::new();
    for &(flag, path) in outputs {
        check_output(path).map_err(|e| std::io::Error::new(e.kind(), format!("--{flag}: {e}")))?;
        let id = identity(path)?;
        if let Some((other, _)) = seen.iter().find(|(_, p)| *p == id) {
            return Err(at(
                path,
                format!("given for both --{other} and --{flag}: each output needs its own file"),
                std::io::ErrorKind::InvalidInput,
            ));
        }
        for &(input, input_path) in inputs {
            if identity(input_path).is_ok_and(|i| i == id) {
                return Err(at(
                    path,
                    format!("--{flag} would overwrite the input --{input}"),
                    std::io::ErrorKind::InvalidInput,
                ));
            }
        }
        seen.push((flag, id));
    }
    Ok(())
}

/// Write `bytes` to `path` atomically, as the module says.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    use std::io::ErrorKind;
    let target = resolve(path)?;
    let permissions = match std::fs::metadata(&target) {
        Ok(m) if m.is_file() => Some(m.permissions()),
        Ok(_) => {
            return Err(at(
                path,
                "not a regular file (a device, folder or pipe): refusing to replace it",
                ErrorKind::InvalidInput,
            ))
        }
        Err(e) if e.kind() == ErrorKind::NotFound => None,
        Err(e) => return Err(named(path, e)),
    };
    let dir = target
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    if !dir.is_dir() {
        return Err(at(dir, "no such folder", ErrorKind::NotFound));
    }
    let name = target
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = dir.join(format!(".{name}.{}.tmp", std::process::id()));
    let written = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        if let Some(p) = permissions {
            f.set_permissions(p)?;
        }
        f.sync_all()
    })();
    if let Err(e) = written {
        let _ = std::fs::remove_file(&tmp);
        return Err(named(path, e));
    }
    std::fs::rename(&tmp, &target).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        named(path, e)
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::unix::fs::{FileTypeExt, PermissionsExt};

    fn temp_dir(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("cat_env_io_{tag}_{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn a_symlink_loop_is_refused_by_name_before_and_at_the_write() {
        let d = temp_dir("loop");
        let (a, b) = (d.join("loopA"), d.join("loopB"));
        std::os::unix::fs::symlink(&b, &a).unwrap();
        std::os::unix::fs::symlink(&a, &b).unwrap();
        for err in [
            write_atomic(&a, b"x").unwrap_err().to_string(),
            check_output(&a).unwrap_err().to_string(),
        ] {
            assert!(
                err.contains("loopA") && err.contains("symbolic links"),
                "{err}"
            );
        }
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn outputs_are_refused_before_work_when_they_collide_or_cannot_be_written() {
        let d = temp_dir("outputs");
        let (csv, png) = (d.join("out.csv"), d.join("out.png"));
        let table = d.join("table.csv");
        std::fs::write(&table, "t").unwrap();
        assert!(
            check_outputs(&[("csv", &csv), ("histogram", &png)], &[("policy", &table)]).is_ok()
        );
        let err = check_outputs(&[("csv", &csv), ("histogram", &csv)], &[])
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("--csv") && err.contains("--histogram"),
            "{err}"
        );
        // The same file by another name: through a link, or with `..`.
        let link = d.join("link.csv");
        std::os::unix::fs::symlink(&table, &link).unwrap();
        let dotted = d.join("sub/../table.csv");
        std::fs::create_dir(d.join("sub")).unwrap();
        for out in [&table, &link, &dotted] {
            let err = check_outputs(&[("out", out)], &[("policy", &table)])
                .unwrap_err()
                .to_string();
            assert!(err.contains("--out") && err.contains("--policy"), "{err}");
        }
        // A folder, a missing folder, a FIFO.
        let err = check_outputs(&[("out", &d)], &[]).unwrap_err().to_string();
        assert!(
            err.contains("--out") && err.contains("not a regular file"),
            "{err}"
        );
        let missing = d.join("nowhere/x.csv");
        let err = check_outputs(&[("csv", &missing)], &[])
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("--csv") && err.contains("no such folder"),
            "{err}"
        );
        let fifo = d.join("fifo");
        let made = std::process::Command::new("mkfifo").arg(&fifo).status();
        if made.is_ok_and(|s| s.success()) {
            let err = check_output(&fifo).unwrap_err().to_string();
            assert!(err.contains("not a regular file"), "{err}");
        }
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn a_symlink_is_written_through_and_a_file_keeps_its_mode() {
        let d = temp_dir("link");
        let file = d.join("real.csv");
        std::fs::write(&file, "old").unwrap();
        std::fs::set_permissions(&file, std::fs::Permissions::from_mode(0o600)).unwrap();
        let link = d.join("link.csv");
        std::os::unix::fs::symlink("real.csv", &link).unwrap();
        write_atomic(&link, b"new").unwrap();
        assert!(std::fs::symlink_metadata(&link)
            .unwrap()
            .file_type()
            .is_symlink());
        assert_eq!(std::fs::read_to_string(&file).unwrap(), "new");
        let mode = std::fs::metadata(&file).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode, 0o600);
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn a_device_or_a_pipe_is_refused_and_left_as_it_was() {
        let d = temp_dir("dev");
        // A device node like /dev/null (char 1, 3) where we may make one (root),
        // a FIFO where not: neither is a regular file.
        let node = d.join("null");
        let made = std::process::Command::new("mknod")
            .arg(&node)
            .args(["c", "1", "3"])
            .status()
            .is_ok_and(|s| s.success());
        if !made {
            let ok = std::process::Command::new("mkfifo")
                .arg(&node)
                .status()
                .unwrap();
            assert!(ok.success());
        }
        let err = write_atomic(&node, b"x").unwrap_err().to_string();
        assert!(
            err.contains("not a regular file") && err.contains("null"),
            "{err}"
        );
        let kind = std::fs::symlink_metadata(&node).unwrap().file_type();
        assert!(kind.is_char_device() || kind.is_fifo());
        // A folder is refused too, and a missing folder is not created.
        let err = write_atomic(&d, b"x").unwrap_err().to_string();
        assert!(err.contains("not a regular file"), "{err}");
        let missing = d.join("missing").join("x.h");
        let err = write_atomic(&missing, b"x").unwrap_err().to_string();
        assert!(
            err.contains("missing") && err.contains("no such folder"),
            "{err}"
        );
        assert!(!d.join("missing").exists());
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn a_full_disk_names_the_path() {
        // /dev/full refuses every write: the error must say which path.
        let err = write_atomic(Path::new("/dev/full"), b"x")
            .unwrap_err()
            .to_string();
        assert!(err.contains("/dev/full"), "{err}");
    }
}

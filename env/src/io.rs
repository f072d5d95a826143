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
//! * a missing folder is an error: nothing is created unasked.
//!
//! Every error names the path.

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

/// Where a write to `path` lands: `path`, or the file its symlinks point to.
fn resolve(path: &Path) -> std::io::Result<PathBuf> {
    match std::fs::symlink_metadata(path) {
        Ok(m) if m.file_type().is_symlink() => {
            let target = std::fs::read_link(path).map_err(|e| named(path, e))?;
            let target = match target.is_absolute() {
                true => target,
                false => path.parent().unwrap_or(Path::new(".")).join(target),
            };
            resolve(&target)
        }
        _ => Ok(path.to_path_buf()),
    }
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

//! TensorBoard event files, written by hand.
//!
//! tensorboard-rs 0.5.9 (the first choice) writes from a background thread that
//! panics on any I/O error, loses events still queued when the process exits
//! without dropping it, names two writers created in the same second alike (the
//! second truncates the first) and pulls in protobuf 2, which has a RustSec
//! advisory. What TensorBoard needs for scalars is small: TFRecord framing (length,
//! masked CRC-32C, payload, masked CRC-32C) around three protobuf messages. This
//! writer does that synchronously, returns every error, opens its file with
//! `create_new` so nothing is ever truncated, and `flush` really writes.
//! `tests/tensorboard.rs` reads its files back with TensorBoard's own
//! `EventAccumulator`.

use std::fs::{File, OpenOptions};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::{SystemTime, UNIX_EPOCH};

const CRC32C: crc::Crc<u32> = crc::Crc::<u32>::new(&crc::CRC_32_ISCSI);
static WRITERS: AtomicU32 = AtomicU32::new(0);

fn masked_crc(data: &[u8]) -> u32 {
    let c = CRC32C.checksum(data);
    c.rotate_right(15).wrapping_add(0xa282_ead8)
}

fn varint(mut v: u64, out: &mut Vec<u8>) {
    while v >= 0x80 {
        out.push((v as u8) | 0x80);
        v >>= 7;
    }
    out.push(v as u8);
}

fn bytes_field(field: u32, data: &[u8], out: &mut Vec<u8>) {
    varint(((field << 3) | 2) as u64, out);
    varint(data.len() as u64, out);
    out.extend_from_slice(data);
}

fn now_s() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_secs_f64())
        .unwrap_or(0.0)
}

/// Writes scalar summaries into one event file of a log folder.
pub struct EventWriter {
    file: BufWriter<File>,
    path: PathBuf,
}

impl EventWriter {
    /// A new event file in `logdir` (created if needed). Never truncates a file.
    pub fn new(logdir: &Path) -> std::io::Result<Self> {
        std::fs::create_dir_all(logdir)?;
        let host = std::env::var("HOSTNAME").unwrap_or_else(|_| "localhost".into());
        let n = WRITERS.fetch_add(1, Ordering::SeqCst);
        let name = format!(
            "events.out.tfevents.{:010}.{host}.{}.{n}",
            now_s() as u64,
            std::process::id()
        );
        let path = logdir.join(name);
        let file = OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&path)?;
        let mut w = EventWriter {
            file: BufWriter::new(file),
            path,
        };
        // The first event names the file version.
        let mut ev = Vec::new();
        ev.push(0x09);
        ev.extend_from_slice(&now_s().to_le_bytes());
        bytes_field(3, b"brain.Event:2", &mut ev);
        w.record(&ev)?;
        w.flush()?;
        Ok(w)
    }

    /// The event file's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    fn record(&mut self, data: &[u8]) -> std::io::Result<()> {
        let len = (data.len() as u64).to_le_bytes();
        self.file.write_all(&len)?;
        self.file.write_all(&masked_crc(&len).to_le_bytes())?;
        self.file.write_all(data)?;
        self.file.write_all(&masked_crc(data).to_le_bytes())
    }

    /// One scalar at a step.
    pub fn scalar(&mut self, tag: &str, value: f32, step: u64) -> std::io::Result<()> {
        let mut val = Vec::new();
        bytes_field(1, tag.as_bytes(), &mut val);
        val.push(0x15); // field 2, fixed32: simple_value
        val.extend_from_slice(&value.to_le_bytes());
        let mut summary = Vec::new();
        bytes_field(1, &val, &mut summary);
        let mut ev = Vec::new();
        ev.push(0x09); // field 1, fixed64: wall_time
        ev.extend_from_slice(&now_s().to_le_bytes());
        ev.push(0x10); // field 2, varint: step
        varint(step, &mut ev);
        bytes_field(5, &summary, &mut ev);
        self.record(&ev)
    }

    /// Write everything buffered to the file.
    pub fn flush(&mut self) -> std::io::Result<()> {
        self.file.flush()
    }
}

impl Drop for EventWriter {
    fn drop(&mut self) {
        let _ = self.file.flush();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc32c_matches_the_standard_check_value() {
        assert_eq!(CRC32C.checksum(b"123456789"), 0xE306_9283);
    }

    #[test]
    fn two_writers_in_one_folder_keep_separate_files() {
        let dir = tempfile::tempdir().unwrap();
        let mut a = EventWriter::new(dir.path()).unwrap();
        let mut b = EventWriter::new(dir.path()).unwrap();
        a.scalar("x", 1.0, 0).unwrap();
        b.scalar("x", 2.0, 0).unwrap();
        assert_ne!(a.path(), b.path());
        drop((a, b));
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 2);
    }
}

//! The `.rrd` file both Rerun sinks write: Rerun's own log encoding (LZ4-compressed chunks,
//! the footer `rerun rrd verify` checks), encoded on the thread that hands it the chunks
//! (Rerun's `RecordingStream` thread), through a buffer, with its write errors returned to the
//! sink.
//!
//! Why not Rerun's `FileSink` (`RecordingStreamBuilder::save`): a write that fails there (a
//! full disk, a path gone) only reaches Rerun's logger, and the run ends as if the log were
//! whole. Here the sink's `finish` fails, naming the file. The CPU is the same (`just
//! realtime`, docs/decisions.md, session 18); writing without LZ4 would save 0.3-0.7 % of a
//! run's CPU for files 2-8 times larger, so the compression stays.

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, MutexGuard};

use rerun::external::re_build_info::CrateVersion;
use rerun::external::re_log_encoding::{Encoder, EncodingOptions};
use rerun::log::LogMsg;
use rerun::sink::{LogSink, SinkFlushError};

/// Buffers up to this much before writing (a frame's PNG is tens of kB; larger chunks are
/// written through).
const WRITE_BUFFER_BYTES: usize = 1 << 20;

struct Writer {
    encoder: Option<Encoder<BufWriter<File>>>,
    /// The first error, with the file's path: later writes are skipped.
    error: Option<String>,
    path: PathBuf,
}

/// The sink half, handed to Rerun; [`RrdFile`] keeps the other half to finish the file.
struct RrdSink(Arc<Mutex<Writer>>);

/// An `.rrd` file being written; [`RrdFile::recording`] starts its stream.
pub struct RrdFile {
    writer: Arc<Mutex<Writer>>,
}

/// An error of the file at `path`, as reported.
fn at(path: &Path, e: impl std::fmt::Display) -> String {
    format!("{}: {e}", path.display())
}

fn locked(w: &Mutex<Writer>) -> MutexGuard<'_, Writer> {
    // A panic while encoding may have left half a message in the buffer: the file is failed.
    w.lock().unwrap_or_else(|poisoned| {
        let mut w = poisoned.into_inner();
        let failed = at(&w.path, "a panic while encoding a message");
        w.error.get_or_insert(failed);
        w
    })
}

impl RrdFile {
    /// Creates `path` and its stream header.
    pub fn create(path: &Path) -> Result<RrdFile, String> {
        let file = File::create(path).map_err(|e| at(path, e))?;
        let buffered = BufWriter::with_capacity(WRITE_BUFFER_BYTES, file);
        let encoder = Encoder::new_eager(CrateVersion::LOCAL, EncodingOptions::PROTOBUF_COMPRESSED, buffered).map_err(|e| at(path, e))?;
        let writer = Arc::new(Mutex::new(Writer { encoder: Some(encoder), error: None, path: path.to_path_buf() }));
        Ok(RrdFile { writer })
    }

    /// A recording stream into this file.
    pub fn recording(&self, builder: rerun::RecordingStreamBuilder) -> rerun::RecordingStreamResult<rerun::RecordingStream> {
        let sink: Box<dyn LogSink> = Box::new(RrdSink(self.writer.clone()));
        builder.set_sinks(vec![sink])
    }

    /// Ends the file (footer, flush) once `rec` has been flushed; the first error of the whole
    /// file, if any, with its path.
    pub fn finish(&self, rec: &rerun::RecordingStream) -> Result<(), String> {
        let flushed = rec.flush_blocking();
        let mut w = locked(&self.writer);
        let Writer { encoder, error, path } = &mut *w;
        if let Some(mut encoder) = encoder.take() {
            let ended = encoder.finish().and_then(|()| encoder.flush_blocking());
            if let Err(e) = ended {
                error.get_or_insert_with(|| at(path, e));
            }
        }
        // A flush that failed in our sink has said so above, with the path.
        if let Err(e) = flushed {
            error.get_or_insert_with(|| at(path, e));
        }
        match error {
            Some(e) => Err(e.clone()),
            None => Ok(()),
        }
    }
}

impl LogSink for RrdSink {
    fn send(&self, msg: LogMsg) {
        let mut w = locked(&self.0);
        let Writer { encoder, error, path } = &mut *w;
        // After `finish` (nothing is logged then: the sinks finish last) or after an error,
        // messages are dropped; the error is already the file's.
        if let (Some(encoder), None) = (encoder, &error)
            && let Err(e) = encoder.append(&msg)
        {
            *error = Some(at(path, e));
        }
    }

    fn flush_blocking(&self, _timeout: std::time::Duration) -> Result<(), SinkFlushError> {
        let mut w = locked(&self.0);
        let Writer { encoder, error, path } = &mut *w;
        if let Some(encoder) = encoder
            && let Err(e) = encoder.flush_blocking()
        {
            error.get_or_insert_with(|| at(path, e));
        }
        match error {
            Some(e) => Err(SinkFlushError::failed(e.clone())),
            None => Ok(()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::RrdFile;

    #[test]
    fn a_file_is_written_in_full_and_a_failed_write_is_reported() {
        let dir = std::env::temp_dir().join(format!("eventpro-rrd-file-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        let path = dir.join("t.rrd");
        let file = RrdFile::create(&path).expect("create");
        let rec = file.recording(rerun::RecordingStreamBuilder::new("eventpro-test")).expect("stream");
        rec.log("x", &rerun::Scalars::single(1.0)).expect("log");
        file.finish(&rec).expect("finish");
        let written = std::fs::read(&path).expect("read");
        // Rerun's stream header and, after the chunks and the footer's manifest, its stream
        // footer, both starting with the format's `RRF2`.
        assert_eq!(&written[..4], b"RRF2", "{:?}", &written[..8.min(written.len())]);
        let tail = &written[written.len().saturating_sub(64)..];
        assert!(tail.windows(4).any(|w| w == b"RRF2"), "no stream footer in the last 64 bytes: {tail:?}");
        drop(rec);
        assert!(RrdFile::create(&dir.join("missing/t.rrd")).is_err_and(|e| e.contains("missing")));
        std::fs::remove_dir_all(&dir).ok();
        // A device that refuses every write: the file's end reports it, with the path.
        let full = std::path::Path::new("/dev/full");
        if let Ok(file) = RrdFile::create(full) {
            let rec = file.recording(rerun::RecordingStreamBuilder::new("eventpro-test")).expect("stream");
            rec.log("x", &rerun::Scalars::single(1.0)).expect("log");
            let ended = file.finish(&rec);
            assert!(ended.as_ref().is_err_and(|e| e.contains("/dev/full")), "{ended:?}");
        }
    }
}

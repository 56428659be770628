//! The recording's file, readable after a kill at any moment: what the MCAP writer
//! emits is held in memory and reaches the file whole (one write), each time followed by
//! an interim footer (no summary section) and the closing magic, which the next write
//! overwrites. So the file on disk always ends as an MCAP file does, and the standard
//! readers (Python's `make_reader`, Foxglove) read it to its last complete chunk; only
//! [`Sealed::finish`]'s real footer points at a summary section.
//!
//! State: the file, the offset where the next bytes go (the interim footer's start), and
//! the bytes emitted since the last seal.

use std::fs::File;
use std::io::{Seek, SeekFrom, Write};
use std::os::unix::fs::FileExt;
use std::sync::{Arc, Mutex};

/// Opcodes of the records of the interim end (spec: "Data End", "Footer").
const OP_DATA_END: u8 = 0x0F;
pub const OP_FOOTER: u8 = 0x02;

/// A footer's `summary_start` is the byte offset 9 after the footer's own start (its
/// opcode and length go first); 0 says "no summary section".
pub const FOOTER_BYTES: usize = 1 + 8 + 8 + 8 + 4;

struct Inner {
    file: File,
    /// Where the bytes not yet sealed go.
    at: u64,
    pending: Vec<u8>,
}

/// A cloneable handle on the file: the MCAP writer owns one, the recorder another (to
/// seal after each record it hands the writer).
#[derive(Clone)]
pub struct Sealed(Arc<Mutex<Inner>>);

/// The interim end: Data End (no CRC), a Footer without summary, the magic.
fn interim_end() -> Vec<u8> {
    let mut v = Vec::with_capacity(13 + FOOTER_BYTES + 8);
    v.push(OP_DATA_END);
    v.extend_from_slice(&4u64.to_le_bytes());
    v.extend_from_slice(&0u32.to_le_bytes());
    v.push(OP_FOOTER);
    v.extend_from_slice(&20u64.to_le_bytes());
    v.extend_from_slice(&0u64.to_le_bytes()); // summary_start
    v.extend_from_slice(&0u64.to_le_bytes()); // summary_offset_start
    v.extend_from_slice(&0u32.to_le_bytes()); // summary_crc
    v.extend_from_slice(mcap::MAGIC);
    v
}

impl Sealed {
    pub fn new(file: File) -> Sealed {
        Sealed(Arc::new(Mutex::new(Inner { file, at: 0, pending: Vec::new() })))
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Inner> {
        self.0.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
    }

    /// Writes what the writer emitted since the last seal, and the interim end behind
    /// it, in one write; a no-op when nothing was emitted.
    pub fn seal(&self) -> std::io::Result<()> {
        let mut g = self.lock();
        if g.pending.is_empty() {
            return Ok(());
        }
        let mut bytes = std::mem::take(&mut g.pending);
        let n = bytes.len() as u64;
        let end = interim_end();
        bytes.extend_from_slice(&end);
        if let Err(e) = g.file.write_all_at(&bytes, g.at) {
            // a full disk took part of it: put the interim end back where it was (its
            // blocks are the file's already) and cut what follows, so that the file
            // still reads to its last sealed chunk
            let _ = g.file.write_all_at(&end, g.at);
            let _ = g.file.set_len(g.at + end.len() as u64);
            return Err(e);
        }
        g.at += n;
        Ok(())
    }

    /// After the writer's own finish: its bytes (summary, real footer, magic) go where
    /// the interim end was, and the file ends with them.
    pub fn finish(&self) -> std::io::Result<()> {
        let mut g = self.lock();
        let bytes = std::mem::take(&mut g.pending);
        g.file.write_all_at(&bytes, g.at)?;
        g.at += bytes.len() as u64;
        let end = g.at;
        g.file.set_len(end)?;
        g.file.sync_all()
    }
}

impl Write for Sealed {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.lock().pending.extend_from_slice(buf);
        Ok(buf.len())
    }

    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

impl Seek for Sealed {
    /// Only the position is asked for (the writer does not seek back:
    /// `disable_seeking`); any other seek is refused.
    fn seek(&mut self, to: SeekFrom) -> std::io::Result<u64> {
        let g = self.lock();
        let here = g.at + g.pending.len() as u64;
        match to {
            SeekFrom::Current(0) => Ok(here),
            SeekFrom::Start(p) if p == here => Ok(here),
            _ => Err(std::io::Error::new(std::io::ErrorKind::Unsupported, "the recording is written forward only")),
        }
    }
}

//! Checkpoint files: the whole state of a run, written atomically and read back bit for bit, so
//! a run killed at any moment resumes from its last checkpoint and ends exactly as an
//! uninterrupted run would.
//!
//! Layout of a checkpoint file:
//! 1. the line `sandrubber checkpoint <FORMAT>`;
//! 2. one line of JSON, the [`Header`]: what kind of run it is, the program version that wrote
//!    it, the step and stage, the run's whole configuration, and the payload's length and
//!    SHA-256;
//! 3. the payload: the run state encoded as MessagePack (every `f64` stored as its 64 bits — a
//!    text format would need care to round-trip and is ~3× larger; self-describing, which the
//!    internally tagged contact-law enums need).
//!
//! The file is written next to its target under a temporary name and renamed over it only when
//! complete and synced ([`crate::io::atomic::AtomicFile`]), so a kill while writing leaves the
//! previous checkpoint intact. On reading, the magic line, the format, the kind, the program
//! version, the payload length and the checksum are verified before anything is decoded: a
//! foreign, truncated or corrupted file is refused with a message that says which of these failed.

use super::atomic::{AtomicFile, IoError};
use crate::harness::sha256::hex_digest;
use serde::{de::DeserializeOwned, Deserialize, Serialize};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Version of the file layout (bump when the header or the framing changes).
pub const FORMAT: u32 = 1;
const MAGIC: &str = "sandrubber checkpoint";

/// Version of the run state the payload encodes, within one program version: bumped when a
/// saved type changes (2: the contact history became one cache line, its flag and bond moved to
/// the gate and the rolling moment to an array of its own), so an older checkpoint is refused by
/// name rather than failing to decode.
pub const STATE_LAYOUT: u32 = 2;

/// The program that writes and reads checkpoints: the payload is the in-memory layout of this
/// build's run state, so a checkpoint is resumed by the version that wrote it.
pub fn program() -> String {
    format!(
        "sandrubber {} (state layout {STATE_LAYOUT})",
        env!("CARGO_PKG_VERSION")
    )
}

/// The JSON line that describes a checkpoint.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Header {
    /// Kind of run (`"shear"`, …): a checkpoint is only resumed by the same kind.
    pub kind: String,
    pub program: String,
    /// Steps done in the current stage.
    pub step: u64,
    /// Human-readable stage (e.g. `"layer 2/4 done"`, `"shear step 120000/1200000"`).
    pub stage: String,
    /// Simulated time, s.
    pub time: f64,
    /// The run's full configuration (resumed runs use this one).
    pub config: serde_json::Value,
    pub payload_bytes: u64,
    pub payload_sha256: String,
}

#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    #[error(transparent)]
    Io(#[from] IoError),
    #[error("{path}: cannot read: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: not a sandrubber checkpoint (expected the first line '{MAGIC} {FORMAT}', found {found:?})")]
    Foreign { path: PathBuf, found: String },
    #[error("{path}: checkpoint format {found}, this program reads format {FORMAT}")]
    Format { path: PathBuf, found: String },
    #[error("{path}: header (line 2) is not valid: {reason}")]
    Header { path: PathBuf, reason: String },
    #[error("{path}: is a checkpoint of a '{found}' run, expected a '{expected}' run")]
    Kind {
        path: PathBuf,
        found: String,
        expected: String,
    },
    #[error("{path}: written by {found}, this is {ours}; a checkpoint is resumed by the version that wrote it")]
    Program {
        path: PathBuf,
        found: String,
        ours: String,
    },
    #[error(
        "{path}: truncated or padded: the payload has {found} bytes, the header says {expected}"
    )]
    Length {
        path: PathBuf,
        found: u64,
        expected: u64,
    },
    #[error("{path}: corrupt: the payload's SHA-256 is {found}, the header says {expected}")]
    Checksum {
        path: PathBuf,
        found: String,
        expected: String,
    },
    #[error("{path}: the payload cannot be decoded ({reason}); was it written by another build?")]
    Decode { path: PathBuf, reason: String },
    #[error("{path}: cannot encode the run state: {reason}")]
    Encode { path: PathBuf, reason: String },
}

/// Writes `state` as a checkpoint at `path` (atomically); returns the file size in bytes.
pub fn write<T: Serialize>(
    path: &Path,
    kind: &str,
    step: u64,
    stage: &str,
    time: f64,
    config: &impl Serialize,
    state: &T,
) -> Result<u64, CheckpointError> {
    let encode = |reason: String| CheckpointError::Encode {
        path: path.to_path_buf(),
        reason,
    };
    let payload = rmp_serde::to_vec(state).map_err(|e| encode(e.to_string()))?;
    let header = Header {
        kind: kind.into(),
        program: program(),
        step,
        stage: stage.into(),
        time,
        config: serde_json::to_value(config).map_err(|e| encode(e.to_string()))?,
        payload_bytes: payload.len() as u64,
        payload_sha256: hex_digest(&payload),
    };
    let head = serde_json::to_string(&header).map_err(|e| encode(e.to_string()))?;
    let mut f = AtomicFile::create(path)?;
    let write = |f: &mut AtomicFile| -> std::io::Result<()> {
        writeln!(f, "{MAGIC} {FORMAT}")?;
        writeln!(f, "{head}")?;
        f.write_all(&payload)
    };
    write(&mut f).map_err(|e| f.write_error(e))?;
    f.commit()?;
    Ok((MAGIC.len() + 3 + head.len() + 1 + payload.len()) as u64)
}

/// Reads and verifies the header and the payload bytes of the checkpoint at `path`.
pub fn read_raw(path: &Path, kind: &str) -> Result<(Header, Vec<u8>), CheckpointError> {
    let p = || path.to_path_buf();
    let bytes =
        std::fs::read(path).map_err(|source| CheckpointError::Read { path: p(), source })?;
    let line = |from: usize| -> (&[u8], usize) {
        match bytes[from..].iter().position(|&b| b == b'\n') {
            Some(k) => (&bytes[from..from + k], from + k + 1),
            None => (&bytes[from..], bytes.len()),
        }
    };
    let (first, next) = line(0);
    let first = String::from_utf8_lossy(first);
    let Some(version) = first.strip_prefix(MAGIC) else {
        let found: String = first.chars().take(60).collect();
        return Err(CheckpointError::Foreign { path: p(), found });
    };
    if version.trim() != FORMAT.to_string() {
        return Err(CheckpointError::Format {
            path: p(),
            found: version.trim().to_string(),
        });
    }
    let (head, start) = line(next);
    let header: Header = serde_json::from_slice(head).map_err(|e| CheckpointError::Header {
        path: p(),
        reason: e.to_string(),
    })?;
    if header.kind != kind {
        return Err(CheckpointError::Kind {
            path: p(),
            found: header.kind,
            expected: kind.into(),
        });
    }
    if header.program != program() {
        return Err(CheckpointError::Program {
            path: p(),
            found: header.program,
            ours: program(),
        });
    }
    let payload = bytes[start..].to_vec();
    if payload.len() as u64 != header.payload_bytes {
        return Err(CheckpointError::Length {
            path: p(),
            found: payload.len() as u64,
            expected: header.payload_bytes,
        });
    }
    let sha = hex_digest(&payload);
    if sha != header.payload_sha256 {
        return Err(CheckpointError::Checksum {
            path: p(),
            found: sha,
            expected: header.payload_sha256,
        });
    }
    Ok((header, payload))
}

/// Reads, verifies and decodes the checkpoint at `path`, which must be of `kind`.
pub fn read<T: DeserializeOwned>(path: &Path, kind: &str) -> Result<(Header, T), CheckpointError> {
    let (header, payload) = read_raw(path, kind)?;
    let state = rmp_serde::from_slice(&payload).map_err(|e| CheckpointError::Decode {
        path: path.to_path_buf(),
        reason: e.to_string(),
    })?;
    Ok((header, state))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, Serialize, Deserialize, PartialEq)]
    struct S {
        x: Vec<f64>,
        n: u64,
    }

    fn dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("sandrubber-ckpt-{name}-{}", std::process::id()));
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn round_trip_is_bit_exact_and_damage_is_refused() {
        let d = dir("rt");
        let p = d.join("c.bin");
        // Values whose decimal forms are long or special: bits must survive exactly.
        let s = S {
            x: vec![
                0.1 + 0.2,
                f64::MIN_POSITIVE,
                -0.0,
                1e-310,
                std::f64::consts::PI,
            ],
            n: 7,
        };
        write(
            &p,
            "test",
            3,
            "stage",
            0.5,
            &serde_json::json!({"a": 1}),
            &s,
        )
        .unwrap();
        let (h, back): (Header, S) = read(&p, "test").unwrap();
        assert_eq!(h.step, 3);
        for (a, b) in s.x.iter().zip(&back.x) {
            assert_eq!(a.to_bits(), b.to_bits());
        }
        // Wrong kind.
        let e = read::<S>(&p, "shear").unwrap_err().to_string();
        assert!(e.contains("'test' run, expected a 'shear'"), "{e}");
        // Written by a build with the earlier state layout (its header names no layout).
        let bytes = std::fs::read(&p).unwrap();
        let ours = program().into_bytes();
        let at = bytes
            .windows(ours.len())
            .position(|w| w == ours.as_slice())
            .expect("the header names the program");
        let mut old = bytes[..at].to_vec();
        old.extend(format!("sandrubber {}", env!("CARGO_PKG_VERSION")).bytes());
        old.extend(&bytes[at + ours.len()..]);
        let q = d.join("old.bin");
        std::fs::write(&q, &old).unwrap();
        let e = read::<S>(&q, "test").unwrap_err().to_string();
        assert!(e.contains(&format!("this is {}", program())), "{e}");
        // Flipped payload byte.
        let mut bytes = std::fs::read(&p).unwrap();
        let last = bytes.len() - 1;
        bytes[last] ^= 1;
        std::fs::write(&p, &bytes).unwrap();
        let e = read::<S>(&p, "test").unwrap_err().to_string();
        assert!(e.contains("corrupt"), "{e}");
        // Truncated.
        std::fs::write(&p, &bytes[..bytes.len() - 5]).unwrap();
        let e = read::<S>(&p, "test").unwrap_err().to_string();
        assert!(e.contains("truncated"), "{e}");
        // Foreign file.
        std::fs::write(&p, "solid grain\nendsolid\n").unwrap();
        let e = read::<S>(&p, "test").unwrap_err().to_string();
        assert!(e.contains("not a sandrubber checkpoint"), "{e}");
        std::fs::remove_dir_all(&d).ok();
    }
}

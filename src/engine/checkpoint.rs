//! Checkpoints: everything a run needs to continue as if it had never
//! stopped — the run loop's progress (samples, snapshots, trajectories so
//! far) and the engine's complete state — in one file, `checkpoint.bin`,
//! written atomically every K samples.
//!
//! Format: the 8 bytes `TALUSCK2`, the SHA-256 (32 bytes) of everything
//! after it, the header's length (u64 LE), the header (JSON), then the
//! engine's blobs back to back, each listed in the header with its length.
//! The checksum is verified before anything is decoded: a file damaged on
//! disk is refused as such (and kept), never restored into a run that then
//! fails as "not finite". Blobs hold numbers as their exact little-endian bytes,
//! so a resumed CPU run is bit-identical to an uninterrupted one; the JSON
//! header's floats round-trip exactly (serde_json `float_roundtrip`).

use std::io::Write;
use std::path::Path;

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use super::driver::Progress;
use crate::error::{Error, InputError, Location, Result};
use crate::io::write_atomically;
use crate::physics::Vec3;

const MAGIC: &[u8; 8] = b"TALUSCK2";
/// Magic, checksum.
const PREAMBLE_BYTES: usize = 8 + 32;
pub const FILE_NAME: &str = "checkpoint.bin";

/// An engine's state: small values in `meta`, arrays as named blobs.
#[derive(Debug, Clone, Default)]
pub struct EngineState {
    pub meta: serde_json::Value,
    pub blobs: Vec<(String, Vec<u8>)>,
}

impl EngineState {
    pub fn put(&mut self, name: &str, bytes: Vec<u8>) {
        self.blobs.push((name.to_string(), bytes));
    }

    pub fn blob(&self, name: &str) -> Result<&[u8]> {
        self.blobs
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, b)| b.as_slice())
            .ok_or_else(|| corrupt(format!("the engine state has no `{name}`")))
    }

    pub fn put_f64s(&mut self, name: &str, values: &[f64]) {
        self.put(name, values.iter().flat_map(|v| v.to_le_bytes()).collect());
    }

    pub fn put_vec3s(&mut self, name: &str, values: &[Vec3]) {
        self.put(
            name,
            values
                .iter()
                .flat_map(|v| [v.x, v.y, v.z])
                .flat_map(f64::to_le_bytes)
                .collect(),
        );
    }

    pub fn put_u32s(&mut self, name: &str, values: &[u32]) {
        self.put(name, values.iter().flat_map(|v| v.to_le_bytes()).collect());
    }

    /// `count` f64 values of blob `name` (an error if it holds another number).
    pub fn f64s(&self, name: &str, count: usize) -> Result<Vec<f64>> {
        let bytes = self.sized(name, count, 8)?;
        Ok(bytes
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
            .collect())
    }

    pub fn vec3s(&self, name: &str, count: usize) -> Result<Vec<Vec3>> {
        let flat = self.f64s(name, 3 * count)?;
        Ok(flat
            .chunks_exact(3)
            .map(|c| Vec3::new(c[0], c[1], c[2]))
            .collect())
    }

    /// u32 values of blob `name`; `count` None accepts any length.
    pub fn u32s(&self, name: &str, count: Option<usize>) -> Result<Vec<u32>> {
        let bytes = match count {
            Some(n) => self.sized(name, n, 4)?,
            None => self.blob(name)?,
        };
        if bytes.len() % 4 != 0 {
            return Err(corrupt(format!("`{name}` is not a whole number of u32")));
        }
        Ok(bytes
            .chunks_exact(4)
            .map(|c| u32::from_le_bytes(c.try_into().expect("4 bytes")))
            .collect())
    }

    fn sized(&self, name: &str, count: usize, width: usize) -> Result<&[u8]> {
        let bytes = self.blob(name)?;
        if bytes.len() != count * width {
            return Err(corrupt(format!(
                "`{name}` holds {} bytes, {} expected",
                bytes.len(),
                count * width
            )));
        }
        Ok(bytes)
    }
}

fn corrupt(message: String) -> Error {
    Error::Input(InputError::new(
        Path::new(FILE_NAME),
        Location::File,
        message,
        "the checkpoint is not from this talus or this scenario: start the run again",
    ))
}

/// What identifies the run a checkpoint belongs to.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct RunIdentity {
    pub talus_version: String,
    /// The scenario file, as given to `talus run`.
    pub scenario: String,
    pub scenario_sha256: String,
    /// Of initial.csv: a sphere file the scenario reads may change too.
    pub initial_csv_sha256: String,
    pub engine: String,
    pub grid: crate::scenario::GridKind,
    pub force_dt: bool,
}

#[derive(Debug, Serialize, Deserialize)]
struct Header {
    run: RunIdentity,
    progress: Progress,
    engine_meta: serde_json::Value,
    blobs: Vec<(String, u64)>,
}

/// A checkpoint as read back.
#[derive(Debug)]
pub struct Checkpoint {
    pub run: RunIdentity,
    pub progress: Progress,
    pub engine: EngineState,
}

/// `TALUS_FAULT_AFTER_CHECKPOINT=N,abort` ends the process at once with
/// status 134 (nothing unwinds or is cleaned up, as after a kill; no core
/// file) just after the run's Nth checkpoint is written; `N,hang` makes it wait there, holding its folder, until killed.
/// For the tests of resume and of the folder lock: a fault at a known
/// point, where a kill after a delay depended on the machine's speed.
pub const FAULT_VARIABLE: &str = "TALUS_FAULT_AFTER_CHECKPOINT";

/// Called by `talus run` after each checkpoint it writes (`written`: how
/// many so far).
pub fn inject_fault(written: u64) {
    let Ok(value) = std::env::var(FAULT_VARIABLE) else {
        return;
    };
    let Some((n, what)) = value.split_once(',') else {
        return;
    };
    if n.trim().parse::<u64>().ok() != Some(written) {
        return;
    }
    match what.trim() {
        "abort" => std::process::exit(134),
        "hang" => loop {
            std::thread::sleep(std::time::Duration::from_secs(3600));
        },
        _ => {}
    }
}

/// Writes `dir/checkpoint.bin` atomically.
pub fn write(
    dir: &Path,
    run: &RunIdentity,
    progress: &Progress,
    engine: &EngineState,
) -> Result<()> {
    let header = Header {
        run: run.clone(),
        progress: progress.clone(),
        engine_meta: engine.meta.clone(),
        blobs: engine
            .blobs
            .iter()
            .map(|(n, b)| (n.clone(), b.len() as u64))
            .collect(),
    };
    let path = dir.join(FILE_NAME);
    let json = serde_json::to_vec(&header).map_err(|e| Error::Simulation {
        time_s: f64::NAN,
        message: format!("cannot write the checkpoint at step {}: {e}", progress.step),
        fix: "the state is not finite; see the series".into(),
    })?;
    let mut digest = Sha256::new();
    digest.update((json.len() as u64).to_le_bytes());
    digest.update(&json);
    for (_, bytes) in &engine.blobs {
        digest.update(bytes);
    }
    let checksum = digest.finalize();
    write_atomically(&path, |w| {
        w.write_all(MAGIC)?;
        w.write_all(&checksum)?;
        w.write_all(&(json.len() as u64).to_le_bytes())?;
        w.write_all(&json)?;
        for (_, bytes) in &engine.blobs {
            w.write_all(bytes)?;
        }
        Ok(())
    })
}

/// Reads `dir/checkpoint.bin`; every defect is an input error naming it.
pub fn read(dir: &Path) -> Result<Checkpoint> {
    let path = dir.join(FILE_NAME);
    let bad = |message: String| {
        Error::Input(InputError::new(
            &path,
            Location::File,
            message,
            "start the run again with `talus run SCENARIO --out DIR`",
        ))
    };
    let bytes = std::fs::read(&path).map_err(|e| {
        Error::Input(InputError::new(
            &path,
            Location::File,
            format!("cannot read the checkpoint: {e}"),
            "resume a folder that `talus run` wrote, or start the run again",
        ))
    })?;
    if bytes.starts_with(b"TALUSCK1") {
        return Err(bad(
            "a checkpoint of an older talus (format TALUSCK1, without a checksum)".into(),
        ));
    }
    if bytes.len() < PREAMBLE_BYTES + 8 || &bytes[..8] != MAGIC {
        return Err(bad("not a talus checkpoint (no TALUSCK2 header)".into()));
    }
    let payload = &bytes[PREAMBLE_BYTES..];
    if Sha256::digest(payload).as_slice() != &bytes[8..PREAMBLE_BYTES] {
        return Err(Error::Input(InputError::new(
            &path,
            Location::File,
            "the checkpoint is damaged: its SHA-256 does not match its contents",
            "restore the file from a copy, or start the run again with `talus run SCENARIO --out DIR` (the damaged file is left as it is)",
        )));
    }
    let header_len = u64::from_le_bytes(payload[..8].try_into().expect("8 bytes")) as usize;
    let body = &payload[8..];
    if header_len > body.len() {
        return Err(bad("truncated header".into()));
    }
    let header: Header = serde_json::from_slice(&body[..header_len])
        .map_err(|e| bad(format!("unreadable header: {e}")))?;
    let mut rest = &body[header_len..];
    let mut engine = EngineState {
        meta: header.engine_meta,
        blobs: Vec::new(),
    };
    for (name, len) in header.blobs {
        let len = len as usize;
        if len > rest.len() {
            return Err(bad(format!("truncated: blob `{name}` is cut short")));
        }
        engine.blobs.push((name, rest[..len].to_vec()));
        rest = &rest[len..];
    }
    if !rest.is_empty() {
        return Err(bad(format!("{} bytes after the last blob", rest.len())));
    }
    Ok(Checkpoint {
        run: header.run,
        progress: header.progress,
        engine,
    })
}

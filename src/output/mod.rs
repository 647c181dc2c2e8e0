//! Run outputs. Every file is written to a temporary name beside its final
//! one and renamed into place when complete, so a killed run never leaves a
//! file that looks whole but is not.

pub mod lock;
pub mod vtk;

use std::fs::{self, File};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use serde::Serialize;
use sha2::{Digest, Sha256};

use crate::engine::driver::{RunRecord, Snapshot, TrajectoryPoint};
use crate::engine::Sample;
use crate::error::{Error, Result};
use crate::scenario::Scenario;
use crate::spheres::{self, Sphere};

/// Writes `path` through a temporary file and an atomic rename.
pub fn write_atomically(
    path: &Path,
    fill: impl FnOnce(&mut BufWriter<File>) -> std::io::Result<()>,
) -> Result<()> {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy())
        .unwrap_or_default();
    let temporary = path.with_file_name(format!(".{name}.partial"));
    let result = (|| {
        let mut w = BufWriter::new(File::create(&temporary)?);
        fill(&mut w)?;
        let file = w.into_inner().map_err(|e| e.into_error())?;
        file.sync_all()?;
        fs::rename(&temporary, path)
    })();
    result.map_err(|e| {
        let _ = fs::remove_file(&temporary);
        Error::io(path, e)
    })
}

/// Lower-case hex SHA-256, the fingerprint of provenance records.
pub fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// The spheres every engine starts from, as a sphere CSV.
pub fn initial_spheres(scenario: &Scenario) -> Vec<(usize, Sphere)> {
    scenario.spheres.iter().copied().enumerate().collect()
}

/// Bytes of `initial.csv` for a scenario (hashed into provenance).
pub fn initial_csv_bytes(scenario: &Scenario) -> Vec<u8> {
    let mut bytes = Vec::new();
    spheres::write_csv(&mut bytes, &initial_spheres(scenario)).expect("writing to memory");
    bytes
}

pub fn write_initial(dir: &Path, scenario: &Scenario) -> Result<PathBuf> {
    let path = dir.join("initial.csv");
    let bytes = initial_csv_bytes(scenario);
    write_atomically(&path, |w| w.write_all(&bytes))?;
    Ok(path)
}

pub fn write_series(path: &Path, samples: &[Sample]) -> Result<()> {
    write_atomically(path, |w| {
        let mut csv = csv::Writer::from_writer(w);
        csv.write_record(Sample::HEADER)?;
        for s in samples {
            csv.write_record(s.record())?;
        }
        csv.flush()
    })
}

/// `<stem>.csv` and `<stem>.vtk`.
pub fn write_snapshot(dir: &Path, stem: &str, snapshot: &Snapshot) -> Result<()> {
    write_atomically(&dir.join(format!("{stem}.csv")), |w| {
        spheres::write_csv(w, &snapshot.spheres)
    })?;
    write_atomically(&dir.join(format!("{stem}.vtk")), |w| {
        vtk::write_polydata(w, snapshot)
    })
}

/// `t_s` and the sphere columns, one row per tracked sphere and sample.
pub fn write_trajectories(path: &Path, points: &[TrajectoryPoint]) -> Result<()> {
    write_atomically(path, |w| {
        let mut csv = csv::Writer::from_writer(w);
        let mut header = vec!["t_s"];
        header.extend(spheres::HEADER);
        csv.write_record(&header)?;
        for p in points {
            let s = &p.sphere;
            let (x, v, o) = (s.position_m, s.velocity_m_s, s.angular_velocity_rad_s);
            let values = [
                p.t_s, x.x, x.y, x.z, s.radius_m, v.x, v.y, v.z, o.x, o.y, o.z,
            ];
            let mut row: Vec<String> = values.iter().map(f64::to_string).collect();
            row.insert(1, p.id.to_string());
            csv.write_record(&row)?;
        }
        csv.flush()
    })
}

/// Provenance of a run, written as run.toml.
#[derive(Debug, Serialize)]
pub struct RunMeta {
    pub talus_version: String,
    pub scenario: String,
    pub scenario_name: String,
    pub scenario_sha256: String,
    pub initial_csv_sha256: String,
    pub engine: String,
    /// The CPU thread count, or the GPU adapter and backend.
    pub device: String,
    pub model: String,
    pub grid: String,
    pub dt_s: f64,
    pub steps: u64,
    pub spheres: usize,
    pub wall_time_s: f64,
    pub finished_unix_s: u64,
    /// "complete", or "stopped" (numerically unsafe: the series ends at
    /// the stop, `stop_reason` says why).
    pub status: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stop_reason: Option<String>,
}

/// Writes series, final state, snapshots, trajectories and, last, run.toml;
/// `stopped` is the reason a run ended early.
pub fn write_run(
    dir: &Path,
    scenario: &Scenario,
    record: &RunRecord,
    stopped: Option<&str>,
) -> Result<()> {
    write_series(&dir.join("series.csv"), &record.samples)?;
    write_snapshot(dir, "final", &record.final_state)?;
    if !record.snapshots.is_empty() {
        let snapshots = dir.join("snapshots");
        fs::create_dir_all(&snapshots).map_err(|e| Error::io(&snapshots, e))?;
        for s in &record.snapshots {
            write_snapshot(&snapshots, &format!("t_{:.6}s", s.t_s), s)?;
        }
    }
    if !record.trajectories.is_empty() {
        write_trajectories(&dir.join("trajectories.csv"), &record.trajectories)?;
    }
    let meta = RunMeta {
        talus_version: env!("CARGO_PKG_VERSION").to_string(),
        scenario: scenario.path.display().to_string(),
        scenario_name: scenario.name.clone(),
        scenario_sha256: scenario.file_sha256.clone(),
        initial_csv_sha256: sha256_hex(&initial_csv_bytes(scenario)),
        engine: record.engine.clone(),
        device: record.device.clone(),
        model: scenario.run.model.name().to_string(),
        grid: scenario.run.grid.name().to_string(),
        dt_s: scenario.run.dt_s,
        steps: record.steps,
        spheres: scenario.spheres.len(),
        wall_time_s: record.wall_time_s,
        finished_unix_s: std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_secs()),
        status: if stopped.is_some() {
            "stopped"
        } else {
            "complete"
        }
        .to_string(),
        stop_reason: stopped.map(str::to_string),
    };
    let text = toml::to_string(&meta).expect("run metadata serialises");
    write_atomically(&dir.join("run.toml"), |w| w.write_all(text.as_bytes()))
}

/// Removes the temporary files of writes a killed run left behind.
pub fn remove_partial_files(dir: &Path) -> Result<()> {
    for entry in fs::read_dir(dir).map_err(|e| Error::io(dir, e))? {
        let path = entry.map_err(|e| Error::io(dir, e))?.path();
        let name = path.file_name().map(|n| n.to_string_lossy().into_owned());
        if name.is_some_and(|n| n.starts_with('.') && n.ends_with(".partial")) {
            fs::remove_file(&path).map_err(|e| Error::io(&path, e))?;
        }
    }
    Ok(())
}

/// Removes a finished run's checkpoint (its outputs are complete).
pub fn remove_checkpoint(dir: &Path) -> Result<()> {
    remove_file_if_present(&dir.join(crate::engine::checkpoint::FILE_NAME))
}

pub fn remove_file_if_present(path: &Path) -> Result<()> {
    match fs::remove_file(path) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(Error::io(path, e)),
        _ => Ok(()),
    }
}

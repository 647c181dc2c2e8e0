//! Run outputs. Every file is written to a temporary name beside its final
//! one and renamed into place when complete, so a killed run never leaves a
//! file that looks whole but is not.

pub mod lock;
pub mod vtk;

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::error::{Error, Result};
use crate::io::{sha256_hex, write_atomically};
use crate::physics::sphere::Sphere;
use crate::record::Sample;
use crate::record::{RunRecord, Snapshot, TrajectoryPoint};
use crate::scenario::Scenario;
use crate::spheres;

/// The spheres every engine starts from, as a sphere CSV.
pub fn initial_spheres(scenario: &Scenario) -> Vec<(usize, Sphere)> {
    scenario.spheres.iter().copied().enumerate().collect()
}

/// Bytes of `initial.csv` for a scenario (hashed into provenance: the
/// identity of a run's setup, which references and checkpoints must
/// match). Spheres of several materials get a `material` column, so a
/// changed material is a changed setup; one material writes none, as
/// before materials per sphere (the stored references' hashes hold).
pub fn initial_csv_bytes(scenario: &Scenario) -> Vec<u8> {
    let mut bytes = Vec::new();
    let names: Vec<&str> = (0..scenario.spheres.len())
        .map(|id| scenario.material_of(id).name.as_str())
        .collect();
    let materials = (scenario.particle_materials.len() > 1).then_some(names.as_slice());
    spheres::write_csv_with_materials(&mut bytes, &initial_spheres(scenario), materials)
        .expect("writing to memory");
    bytes
}

pub fn write_initial(dir: &Path, scenario: &Scenario) -> Result<PathBuf> {
    let path = dir.join("initial.csv");
    let bytes = initial_csv_bytes(scenario);
    write_atomically(&path, |w| w.write_all(&bytes))?;
    Ok(path)
}

pub fn write_series(path: &Path, samples: &[Sample]) -> Result<()> {
    let bytes = series_csv_bytes(samples);
    write_atomically(path, |w| w.write_all(&bytes))
}

/// series.csv's bytes.
pub fn series_csv_bytes(samples: &[Sample]) -> Vec<u8> {
    let mut csv = csv::Writer::from_writer(Vec::new());
    csv.write_record(Sample::HEADER).expect("writing to memory");
    for s in samples {
        csv.write_record(s.record()).expect("writing to memory");
    }
    csv.into_inner().expect("writing to memory")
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
    /// Every file the run wrote, relative to its folder (run.toml itself
    /// aside): what a later fresh run into the folder removes.
    pub outputs: Vec<String>,
}

/// Writes series, final state, snapshots, trajectories and, last, run.toml;
/// `stopped` is the reason a run ended early.
pub fn write_run(
    dir: &Path,
    scenario: &Scenario,
    record: &RunRecord,
    stopped: Option<&str>,
) -> Result<()> {
    let mut outputs: Vec<String> = ["initial.csv", "series.csv", "final.csv", "final.vtk"]
        .map(String::from)
        .to_vec();
    write_series(&dir.join("series.csv"), &record.samples)?;
    write_snapshot(dir, "final", &record.final_state)?;
    if !record.snapshots.is_empty() {
        let snapshots = dir.join(SNAPSHOTS);
        fs::create_dir_all(&snapshots).map_err(|e| Error::io(&snapshots, e))?;
        for s in &record.snapshots {
            let stem = format!("t_{:.6}s", s.t_s);
            write_snapshot(&snapshots, &stem, s)?;
            outputs.extend(["csv", "vtk"].map(|ext| format!("{SNAPSHOTS}/{stem}.{ext}")));
        }
    }
    if !record.trajectories.is_empty() {
        write_trajectories(&dir.join("trajectories.csv"), &record.trajectories)?;
        outputs.push("trajectories.csv".into());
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
        outputs,
    };
    let text = toml::to_string(&meta).expect("run metadata serialises");
    write_atomically(&dir.join("run.toml"), |w| w.write_all(text.as_bytes()))
}

/// The folder of a run's extra snapshots.
const SNAPSHOTS: &str = "snapshots";

/// The outputs of runs whose run.toml lists none (written before the
/// list existed): the fixed names, and the snapshots' `t_*s.csv|vtk`.
fn standard_outputs(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = [
        "initial.csv",
        "series.csv",
        "final.csv",
        "final.vtk",
        "trajectories.csv",
    ]
    .map(String::from)
    .to_vec();
    if let Ok(entries) = fs::read_dir(dir.join(SNAPSHOTS)) {
        for entry in entries.flatten() {
            let name = entry.file_name().to_string_lossy().into_owned();
            if name.starts_with("t_") && (name.ends_with("s.csv") || name.ends_with("s.vtk")) {
                names.push(format!("{SNAPSHOTS}/{name}"));
            }
        }
    }
    names
}

/// Whether `name` (from a run.toml) is an output talus writes: a file in
/// the folder, or in its snapshots folder; never a path out of it.
fn is_run_output(name: &str) -> bool {
    let parts: Vec<&str> = name.split('/').collect();
    let plain = |p: &str| !p.is_empty() && p != "." && p != ".." && !p.contains('\\');
    match parts.as_slice() {
        [file] => plain(file),
        [folder, file] => *folder == SNAPSHOTS && plain(file),
        _ => false,
    }
}

/// Before a fresh run into `dir`: removes the outputs the previous run
/// wrote there (the list in its run.toml, or the standard names when it
/// has none), its checkpoint and its run.toml, and nothing else.
pub fn remove_previous_run(dir: &Path) -> Result<()> {
    let meta = dir.join("run.toml");
    let listed: Option<Vec<String>> = fs::read_to_string(&meta)
        .ok()
        .and_then(|text| text.parse::<toml::Table>().ok())
        .and_then(|table| {
            table.get("outputs")?.as_array().map(|a| {
                a.iter()
                    .filter_map(|v| v.as_str().map(str::to_string))
                    .collect()
            })
        });
    let outputs = listed.unwrap_or_else(|| standard_outputs(dir));
    for name in outputs.iter().filter(|n| is_run_output(n)) {
        remove_file_if_present(&dir.join(name))?;
    }
    // The snapshots folder goes if the old run's files were all it held.
    let _ = fs::remove_dir(dir.join(SNAPSHOTS));
    remove_checkpoint(dir)?;
    remove_file_if_present(&meta)
}

/// Refuses `dir` as a run's output folder when it holds a stored
/// reference (`meta.toml` of `talus reference`): the run would replace the
/// reference code's files with talus's, and `validate` would then compare
/// talus with itself.
pub fn refuse_reference_folder(dir: &Path) -> Result<()> {
    if dir.join("meta.toml").is_file() {
        return Err(Error::Input(crate::error::InputError::new(
            dir,
            crate::error::Location::File,
            "holds a stored reference (meta.toml): a run would overwrite the reference code's results",
            "choose another --out folder (references are written by `talus reference`)",
        )));
    }
    Ok(())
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_run_toml_cannot_make_a_fresh_run_remove_files_outside_its_outputs() {
        for ok in ["series.csv", "snapshots/t_0.500000s.vtk", "final.vtk"] {
            assert!(is_run_output(ok), "{ok}");
        }
        for bad in [
            "../series.csv",
            "/etc/passwd",
            "..",
            ".",
            "",
            "snapshots/../../x",
            "other/x.csv",
            "snapshots/",
            "a\\..\\b",
        ] {
            assert!(!is_run_output(bad), "{bad:?}");
        }
        let root = tempfile::tempdir().unwrap();
        let dir = root.path().join("run");
        fs::create_dir_all(dir.join(SNAPSHOTS)).unwrap();
        fs::write(root.path().join("outside.csv"), "keep").unwrap();
        fs::write(dir.join("series.csv"), "old").unwrap();
        fs::write(dir.join("mine.txt"), "keep").unwrap();
        fs::write(
            dir.join("run.toml"),
            "outputs = [\"series.csv\", \"../outside.csv\", \"/tmp\", \"snapshots/../../outside.csv\"]\n",
        )
        .unwrap();
        remove_previous_run(&dir).unwrap();
        assert!(!dir.join("series.csv").exists());
        assert!(!dir.join("run.toml").exists());
        assert!(dir.join("mine.txt").exists());
        assert!(root.path().join("outside.csv").exists());
        assert!(
            !dir.join(SNAPSHOTS).exists(),
            "the emptied snapshots folder stays"
        );
    }
}

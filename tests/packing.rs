//! The packing pour end to end through the command line on the CPU engine:
//! the bed settles at LIGGGHTS' packing fraction, the outputs are complete
//! and readable. The GPU engine's pours are judged by scripts/test's last
//! step instead (`validate --suite ci --engine gpu`: two realizations of
//! packing-small against the 16 stored ones of each code, a stronger test
//! than one pour against one CPU pour; on lavapipe a packing-poly pour took
//! 113 s with the linked lists and 339 s with the sorted grid, whose slot
//! moves tests/gpu.rs checks step by step on a forming bed).

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use talus::metrics::packing::packing_fraction;
use talus::physics::Vec3;
use talus::scenario::{LoadOptions, Scenario};

/// The central sampling box of packing-poly: |x|, |y| <= 12 mm, 8 <= z <= 48 mm,
/// at least 2 d_max from the walls and below the free surface (~70 mm).
fn central_box() -> (Vec3, Vec3) {
    (
        Vec3::new(-0.012, -0.012, 0.008),
        Vec3::new(0.012, 0.012, 0.048),
    )
}

struct Run {
    dir: PathBuf,
    last: csv::StringRecord,
    header: csv::StringRecord,
}

impl Run {
    fn value(&self, name: &str) -> f64 {
        let k = self.header.iter().position(|h| h == name).unwrap();
        self.last[k].parse().unwrap()
    }

    fn packing_fraction(&self) -> f64 {
        let spheres = talus::spheres::read_csv(&self.dir.join("final.csv")).unwrap();
        let (lo, hi) = central_box();
        packing_fraction(
            spheres.iter().map(|s| (&s.position_m, s.radius_m)),
            &lo,
            &hi,
        )
    }
}

fn run_cpu(out: &Path) -> Run {
    let status = Command::new(env!("CARGO_BIN_EXE_talus"))
        .args(["run", "--engine", "cpu", "--out"])
        .arg(out)
        .arg(common::reference_scenario("packing-poly"))
        .status()
        .unwrap();
    assert!(status.success(), "the run failed");
    let mut series = csv::Reader::from_path(out.join("series.csv")).unwrap();
    let header = series.headers().unwrap().clone();
    let rows: Vec<csv::StringRecord> = series.records().map(Result::unwrap).collect();
    assert_eq!(rows.len(), 101, "a row every 0.01 s from 0 to 1 s");
    Run {
        dir: out.to_path_buf(),
        last: rows.last().unwrap().clone(),
        header,
    }
}

#[test]
fn packing_poly_settles_and_writes_every_output() {
    let dir = tempfile::tempdir().unwrap();
    let run = &run_cpu(&dir.path().join("cpu"));
    let out = &run.dir;
    assert_eq!(run.value("t_s"), 1.0);
    let kinetic = run.value("ke_trans_J") + run.value("ke_rot_J");
    assert!(kinetic < 1e-6, "final kinetic energy {kinetic} J");
    assert_eq!(run.value("n_spheres"), 2000.0);
    assert!(
        run.value("n_contacts") > 2000.0,
        "a settled bed is in contact"
    );

    // initial.csv holds exactly the scenario's spheres.
    let scenario = common::reference_scenario("packing-poly");
    let s = Scenario::load(&scenario, LoadOptions::default()).unwrap();
    let initial = talus::spheres::read_csv(&out.join("initial.csv")).unwrap();
    assert_eq!(initial, s.spheres);
    let final_state = talus::spheres::read_csv(&out.join("final.csv")).unwrap();
    assert_eq!(final_state.len(), 2000);
    assert!(
        final_state.iter().all(|s| s.position_m.z < 0.1),
        "everything fell"
    );

    for file in ["final.vtk", "snapshots/t_0.500000s.vtk"] {
        let vtk = std::fs::read_to_string(out.join(file)).unwrap();
        assert!(vtk.starts_with("# vtk DataFile Version 3.0\n"));
        assert!(
            vtk.contains("POINTS 2000 double\n") && vtk.contains("SCALARS radius_m double 1\n")
        );
    }
    let meta: toml::Table = std::fs::read_to_string(out.join("run.toml"))
        .unwrap()
        .parse()
        .unwrap();
    assert_eq!(meta["steps"].as_integer(), Some(50_000));
    assert_eq!(
        meta["scenario_sha256"].as_str(),
        Some(s.file_sha256.as_str())
    );
    let leftovers: Vec<_> = walk(out)
        .into_iter()
        .filter(|p| p.contains(".partial"))
        .collect();
    assert!(leftovers.is_empty(), "temporary files left: {leftovers:?}");
    let phi = run.packing_fraction();
    eprintln!(
        "CPU engine: packing fraction {phi:.4} in the central box, {} contacts",
        run.value("n_contacts")
    );
    // LIGGGHTS' 16 stored realizations of this pour give φ = 0.5956, σ =
    // 0.0037 between them (docs/validation.md): one talus realization lies
    // within 4σ unless the physics changed (the bound was (0.5, 0.7), 30σ).
    assert!(
        (phi - 0.5956).abs() <= 4.0 * 0.0037,
        "a poured polydisperse bed: φ = {phi}, LIGGGHTS 0.5956 ± 0.0037"
    );
}

fn walk(dir: &Path) -> Vec<String> {
    let mut files = Vec::new();
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            files.extend(walk(&path));
        } else {
            files.push(path.display().to_string());
        }
    }
    files
}

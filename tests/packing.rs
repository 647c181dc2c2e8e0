//! The packing pour end to end through the command line, on every engine:
//! the bed settles, the outputs are complete and readable, and the GPU
//! engine's bed has the CPU engine's packing fraction.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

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

fn run(engine: &str, grid: &str, out: &Path) -> Run {
    let status = Command::new(env!("CARGO_BIN_EXE_talus"))
        .args(["run", "--engine", engine, "--grid", grid, "--out"])
        .arg(out)
        .arg(common::reference_scenario("packing-poly"))
        .status()
        .unwrap();
    assert!(status.success(), "{engine} run failed");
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

/// The CPU run, shared by the tests of this file (it takes about a minute).
fn cpu_run() -> &'static Run {
    static RUN: OnceLock<(tempfile::TempDir, Run)> = OnceLock::new();
    &RUN.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let run = run("cpu", "linked-list", &dir.path().join("cpu"));
        (dir, run)
    })
    .1
}

#[test]
fn packing_poly_settles_and_writes_every_output() {
    let run = cpu_run();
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

/// How far φ of two realizations of the pour may be apart: 3σ of their
/// difference. A pour is chaotic and the GPU's atomics make every run a new
/// realization; over ten runs of this box (CPU; GPU with either grid, with
/// and without the Verlet list) φ spread with σ = 0.0031 (0.5919 … 0.6016).
/// The 0.005 of issue #3 is 1.1σ of a difference: it failed a run at 0.5946
/// against the CPU's 0.6003.
const REALIZATIONS_APART: f64 = 3.0 * 0.0031 * std::f64::consts::SQRT_2;

#[test]
fn gpu_engine_settles_to_the_cpu_packing_fraction_with_either_grid() {
    if common::gpu().is_none() {
        return;
    }
    let cpu = cpu_run();
    let cpu_phi = cpu.packing_fraction();
    let dir = tempfile::tempdir().unwrap();
    let mut fractions = Vec::new();
    for grid in ["linked-list", "sorted"] {
        let gpu = run("gpu", grid, &dir.path().join(grid));
        let meta = std::fs::read_to_string(gpu.dir.join("run.toml")).unwrap();
        assert!(meta.contains("engine = \"gpu\""), "{meta}");
        let kinetic = gpu.value("ke_trans_J") + gpu.value("ke_rot_J");
        let phi = gpu.packing_fraction();
        eprintln!("GPU engine, {grid} grid: packing fraction {phi:.4}, {} contacts, kinetic energy {kinetic:e} J", gpu.value("n_contacts"));
        assert!(kinetic < 1e-6, "{grid}: final kinetic energy {kinetic} J");
        assert!(
            (phi - cpu_phi).abs() <= REALIZATIONS_APART,
            "{grid}: φ = {phi}, CPU φ = {cpu_phi}"
        );
        fractions.push(phi);
    }
    assert!(
        (fractions[0] - fractions[1]).abs() <= REALIZATIONS_APART,
        "the two grids: {fractions:?}"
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

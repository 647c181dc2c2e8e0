//! The packing pour end to end through the command line: the bed settles,
//! and the outputs are complete and readable.

mod common;

use std::process::Command;

use talus::scenario::{LoadOptions, Scenario};

#[test]
fn packing_poly_settles_and_writes_every_output() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let scenario = common::reference_scenario("packing-poly");
    let status = Command::new(env!("CARGO_BIN_EXE_talus"))
        .args(["run", "--engine", "cpu", "--out"])
        .arg(&out)
        .arg(&scenario)
        .status()
        .unwrap();
    assert!(status.success());

    let mut series = csv::Reader::from_path(out.join("series.csv")).unwrap();
    let header = series.headers().unwrap().clone();
    let column = |name: &str| header.iter().position(|h| h == name).unwrap();
    let rows: Vec<csv::StringRecord> = series.records().map(Result::unwrap).collect();
    assert_eq!(rows.len(), 101, "a row every 0.01 s from 0 to 1 s");
    let last = rows.last().unwrap();
    let value = |name: &str| last[column(name)].parse::<f64>().unwrap();
    assert_eq!(value("t_s"), 1.0);
    let kinetic = value("ke_trans_J") + value("ke_rot_J");
    assert!(kinetic < 1e-6, "final kinetic energy {kinetic} J");
    assert_eq!(value("n_spheres"), 2000.0);
    assert!(value("n_contacts") > 2000.0, "a settled bed is in contact");

    // initial.csv holds exactly the scenario's spheres.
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
    let leftovers: Vec<_> = walk(&out)
        .into_iter()
        .filter(|p| p.contains(".partial"))
        .collect();
    assert!(leftovers.is_empty(), "temporary files left: {leftovers:?}");
}

fn walk(dir: &std::path::Path) -> Vec<String> {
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

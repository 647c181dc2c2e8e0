//! The exporters against the real reference binaries (Debian `liggghts` and
//! `yade`, installed by scripts/test), and the stored-reference reader's
//! refusals: missing binary, stale reference, truncated or malformed files.

mod common;

use std::path::Path;
use std::process::Command;

use talus::refcodes::reference;
use talus::refcodes::Code;
use talus::scenario::sphere_mass_kg;

fn talus(args: &[&str], path: Option<&str>) -> std::process::Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_talus"));
    c.args(args);
    if let Some(p) = path {
        c.env("PATH", p);
    }
    c.output().unwrap()
}

fn check_tiny(dir: &Path, code: Code) -> talus::engine::Sample {
    let s = common::load(&dir.join("scenario.toml"));
    let r = reference::load(&s, code).unwrap_or_else(|e| panic!("{e}"));
    let samples = &r.record.samples;
    assert_eq!(
        samples.len(),
        21,
        "{}: 0 .. 500 steps every 25",
        code.name()
    );
    assert_eq!(samples[0].t_s, 0.0);
    assert!((samples[20].t_s - 0.01).abs() < 1e-12);
    assert_eq!(samples[0].n_spheres, 20);
    let last = samples[20];
    let mass = sphere_mass_kg(0.0015, 2500.0);
    eprintln!(
        "{}: {} spheres left, {:.3e} kg discharged, {} wall contacts at the end",
        code.name(),
        last.n_spheres,
        last.discharged_kg,
        last.n_wall_contacts
    );
    assert_eq!(
        last.n_spheres,
        18,
        "{}: two fell through the orifice",
        code.name()
    );
    assert!((last.discharged_kg - 2.0 * mass).abs() < 1e-12 * mass);
    assert_eq!(r.record.final_state.spheres.len(), 18);
    // The others were stopped by the plate: none is below it.
    assert!(r
        .record
        .final_state
        .spheres
        .iter()
        .all(|(_, s)| s.position_m.z > 0.0));
    // They hit it: some time after the start, wall contacts were seen.
    assert!(
        samples.iter().any(|s| s.n_wall_contacts >= 10),
        "{}",
        code.name()
    );
    last
}

#[test]
fn tiny_orifice_case_runs_in_liggghts_and_yade() {
    let dir = tempfile::tempdir().unwrap();
    common::orifice_tiny(dir.path());
    let case = dir.path().to_str().unwrap();
    let o = talus(&["reference", case, "--code", "all"], None);
    assert!(
        o.status.success(),
        "{}\n{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    let serial = check_tiny(dir.path(), Code::Liggghts);
    check_tiny(dir.path(), Code::Yade);

    // The path for references too big for one core: LIGGGHTS under mpirun.
    let o = talus(
        &["reference", case, "--code", "liggghts", "--np", "2"],
        None,
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let parallel = check_tiny(dir.path(), Code::Liggghts);
    assert_eq!(parallel.n_spheres, serial.n_spheres);
    let s = common::load(&dir.path().join("scenario.toml"));
    let meta = reference::load(&s, Code::Liggghts).unwrap().meta;
    assert!(
        meta.command
            .contains("mpirun --allow-run-as-root -np 2 liggghts"),
        "{}",
        meta.command
    );
}

#[test]
fn a_missing_binary_exits_2_with_the_install_line() {
    let dir = tempfile::tempdir().unwrap();
    common::orifice_tiny(dir.path());
    let empty = tempfile::tempdir().unwrap();
    for code in ["liggghts", "yade"] {
        let o = talus(
            &["reference", dir.path().to_str().unwrap(), "--code", code],
            Some(empty.path().to_str().unwrap()),
        );
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{stderr}");
        assert!(
            stderr.contains(&format!("apt-get install -y {code}")),
            "{stderr}"
        );
        assert!(!dir.path().join(code).exists(), "nothing stored");
    }
}

/// A copy of the stored collision-pair case (scenario, spheres, LIGGGHTS
/// reference) to break.
fn copied_case(dir: &Path) -> std::path::PathBuf {
    let source = common::repo().join("reference/collision-pair");
    for name in ["scenario.toml", "spheres.csv"] {
        std::fs::copy(source.join(name), dir.join(name)).unwrap();
    }
    std::fs::create_dir(dir.join("liggghts")).unwrap();
    for e in std::fs::read_dir(source.join("liggghts")).unwrap() {
        let e = e.unwrap();
        std::fs::copy(e.path(), dir.join("liggghts").join(e.file_name())).unwrap();
    }
    dir.join("scenario.toml")
}

fn load_error(scenario: &Path) -> String {
    let s = common::load(scenario);
    match reference::load(&s, Code::Liggghts) {
        Ok(_) => panic!("the broken reference was accepted"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn a_copied_reference_loads_and_an_edited_scenario_makes_it_stale() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = copied_case(dir.path());
    reference::load(&common::load(&scenario), Code::Liggghts).unwrap();
    let text = std::fs::read_to_string(&scenario).unwrap();
    std::fs::write(
        &scenario,
        text.replace("restitution = 0.5", "restitution = 0.6"),
    )
    .unwrap();
    let e = load_error(&scenario);
    assert!(e.contains("stale") && e.contains("meta.toml"), "{e}");
    assert!(e.contains("talus reference"), "says how to refresh: {e}");
}

#[test]
fn truncated_and_malformed_reference_files_are_named_with_their_line() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = copied_case(dir.path());
    let series = dir.path().join("liggghts/series.csv");
    let original = std::fs::read_to_string(&series).unwrap();

    // Cut off in the middle of row 100.
    let cut = original.lines().take(100).collect::<Vec<_>>().join("\n") + "\n0.0000495,1.2";
    std::fs::write(&series, &cut).unwrap();
    let e = load_error(&scenario);
    assert!(e.contains("series.csv:101:"), "{e}");

    // Whole rows, but the run's end is missing.
    let short = original.lines().take(100).collect::<Vec<_>>().join("\n") + "\n";
    std::fs::write(&series, &short).unwrap();
    let e = load_error(&scenario);
    assert!(e.contains("series.csv") && e.contains("ends at t ="), "{e}");

    // A value that is not a number on line 7.
    let mut lines: Vec<String> = original.lines().map(String::from).collect();
    lines[6] = lines[6].replacen(',', ",x", 1);
    std::fs::write(&series, lines.join("\n") + "\n").unwrap();
    let e = load_error(&scenario);
    assert!(
        e.contains("series.csv:7:") && e.contains("ke_trans_J"),
        "{e}"
    );

    std::fs::write(&series, &original).unwrap();
    let trajectories = dir.path().join("liggghts/trajectories.csv");
    let t = std::fs::read_to_string(&trajectories).unwrap();
    std::fs::write(&trajectories, t.replacen("t_s,id", "t_s,ident", 1)).unwrap();
    let e = load_error(&scenario);
    assert!(
        e.contains("trajectories.csv:1:") && e.contains("header"),
        "{e}"
    );
}

/// The elastic impacts exported now and run by the real LIGGGHTS and YADE
/// in this test (the stored references only show what an older exporter
/// wrote): both codes reproduce Hertz's contact time and peak overlap for
/// the pair and the floor (tests/common/impact.rs).
#[test]
fn elastic_impacts_exported_now_match_hertz_in_liggghts_and_yade() {
    let dir = tempfile::tempdir().unwrap();
    let source = common::repo().join("reference/collision-pair-elastic");
    for name in ["scenario.toml", "spheres.csv"] {
        std::fs::copy(source.join(name), dir.path().join(name)).unwrap();
    }
    let o = talus(
        &["reference", dir.path().to_str().unwrap(), "--code", "all"],
        None,
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = common::load(&dir.path().join("scenario.toml"));
    for code in [Code::Liggghts, Code::Yade] {
        let r = reference::load(&s, code).unwrap_or_else(|e| panic!("{e}"));
        eprintln!("{}:", code.name());
        common::impact::check_elastic_pair(&s, &r.record);
        common::impact::check_elastic_wall(&s, &r.record);
    }
}

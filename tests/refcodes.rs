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

fn check_tiny(dir: &Path, code: Code) -> talus::record::Sample {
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

/// The curved walls, exported now and run by the real LIGGGHTS and YADE:
/// elastic spheres (e = 1, μ = 0, no gravity) thrown at the inside of a
/// cylinder (r = 20 mm) and of a cone (radius 8 → 25 mm over z −15 → 5 mm)
/// must leave reflected about the wall's normal, v' = v − 2 (v·n) n: the
/// exported meshes sit where talus's analytic walls are, facing the same
/// way. (Their restitution at e < 1 differs: docs/exports.md.)
#[test]
fn curved_walls_exported_reflect_spheres_in_liggghts_and_yade() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("spheres.csv"),
        "id,x_m,y_m,z_m,r_m,vx_m_s,vy_m_s,vz_m_s\n\
         0,0.0165,0.0,0.06,0.002,1.0,0.0,0.0\n\
         1,0.0,0.0125,-0.006,0.002,0.0,0.0,-1.0\n",
    )
    .unwrap();
    std::fs::write(
        dir.path().join("scenario.toml"),
        format!(
            r#"name = "curved-walls"
gravity_m_s2 = [0.0, 0.0, 0.0]
[domain]
min_m = [-0.03, -0.03, -0.02]
max_m = [0.03, 0.03, 0.1]
{material}[particles]
material = "standard"
file = "spheres.csv"
[[walls]]
name = "cylinder"
[walls.shape]
kind = "cylinder"
center_xy_m = [0.0, 0.0]
radius_m = 0.02
z_min_m = 0.03
z_max_m = 0.09
[[walls]]
name = "cone"
[walls.shape]
kind = "cone"
center_xy_m = [0.0, 0.0]
z_bottom_m = -0.015
radius_bottom_m = 0.008
z_top_m = 0.005
radius_top_m = 0.025
[run]
dt_s = 5.0e-7
duration_s = 0.008
[run.model]
kind = "hertz-mindlin"
[output]
sample_interval_s = 0.001
"#,
            material = common::standard_material(1.0, 0.0)
        ),
    )
    .unwrap();
    let o = talus(
        &["reference", dir.path().to_str().unwrap(), "--code", "all"],
        None,
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = common::load(&dir.path().join("scenario.toml"));
    // The cone's inward normal where sphere 1 meets it: the radius grows
    // 17 mm over 20 mm of height.
    let slope = 17.0 / 20.0;
    let n = talus::physics::Vec3::new(0.0, -1.0, slope).normalize();
    let v = talus::physics::Vec3::new(0.0, 0.0, -1.0);
    let cone_expected = v - 2.0 * v.dot(&n) * n;
    let cylinder_expected = talus::physics::Vec3::new(-1.0, 0.0, 0.0);
    let talus_run = common::run_cpu(&s);
    let mut runs = vec![("talus", talus_run.final_state.spheres.clone())];
    for code in [Code::Liggghts, Code::Yade] {
        let r = reference::load(&s, code).unwrap_or_else(|e| panic!("{e}"));
        runs.push((code.name(), r.record.final_state.spheres.clone()));
    }
    for (who, spheres) in &runs {
        for (id, expected) in [(0, cylinder_expected), (1, cone_expected)] {
            let sphere = spheres
                .iter()
                .find(|(i, _)| *i == id)
                .unwrap_or_else(|| panic!("{who}: sphere {id} missing"))
                .1;
            let got = sphere.velocity_m_s;
            let talus_at = runs[0]
                .1
                .iter()
                .find(|(i, _)| *i == id)
                .unwrap()
                .1
                .position_m;
            let apart_m = (sphere.position_m - talus_at).norm();
            let angle_deg = got.angle(&expected).to_degrees();
            eprintln!(
                "{who}: sphere {id} leaves at {:?} m/s, reflection {:?}: {angle_deg:.2}° apart, speed {:.4}, ends {:.3} mm from talus's sphere",
                got.as_slice(),
                expected.as_slice(),
                got.norm(),
                1e3 * apart_m
            );
            // Elastic: the speed comes back whole in every code (1e-8
            // measured).
            assert!(
                (got.norm() - 1.0).abs() < 1e-3,
                "{who}: sphere {id} speed {}",
                got.norm()
            );
            // talus's walls are analytic; a 128-gon's facet normals are
            // 2.8° apart, so a mesh may turn the rebound by up to 1.4°
            // (LIGGGHTS 0.02°, YADE 0.62° measured); a cone exported with
            // a slope 10 % off turns it by 3°.
            let limit_deg = if *who == "talus" { 0.01 } else { 1.5 };
            assert!(
                angle_deg < limit_deg,
                "{who}: sphere {id} {angle_deg}° off the reflection"
            );
            // Where it ends (8 ms, 6 mm of travel): 0.15–0.21 mm from
            // talus measured (the meshes' several facets make a stiffer,
            // shorter contact); a wall exported 0.25 mm out of place
            // moves it by 0.5 mm.
            assert!(
                apart_m < 5e-4,
                "{who}: sphere {id} ends {apart_m} m from talus's"
            );
        }
    }
}

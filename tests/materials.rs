//! Particle materials per sphere (issue #26): a scenario may mix materials,
//! each contact combining its two as LIGGGHTS and YADE do (E*, G*) with the
//! restitution and friction of its pair. `tests/fixtures/mixture-impacts`
//! holds three head-on impacts whose restitutions differ by which rule
//! applies (a pair entry, a wall's own, a pair entry with a wall), between
//! materials of densities 1 : 1000; each engine and both reference codes
//! must restitute each one, and conserve momentum between unequal masses.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use common::impact;
use talus::record::RunRecord;
use talus::refcodes::{reference, Code};
use talus::scenario::Scenario;

fn talus() -> Command {
    Command::new(env!("CARGO_BIN_EXE_talus"))
}

/// `talus reference CASE --code all`: both codes run the case, their runs
/// stored beside its scenario.
fn run_both_codes(case: &Path, cwd: &Path) {
    let out = talus()
        .current_dir(cwd)
        .env("HOME", cwd)
        .args(["reference", "--code", "all"])
        .arg(case)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}{}",
        String::from_utf8_lossy(&out.stderr),
        String::from_utf8_lossy(&out.stdout)
    );
}

/// A run of `scenario` on `engine` into `out` with a checkpoint every
/// `every` samples, killed after its second (`abort`), resumed, must end
/// in the uninterrupted run's series and final state, byte for byte.
fn check_resume_is_exact(engine: &str, scenario: &Path, every: &str, dir: &Path) {
    let run = |out: &Path, fault: Option<&str>| {
        let mut c = talus();
        c.args([
            "run",
            "--engine",
            engine,
            "--threads",
            "1",
            "--checkpoint-every",
            every,
            "--out",
        ])
        .arg(out)
        .arg(scenario);
        if let Some(f) = fault {
            c.env(talus::engine::checkpoint::FAULT_VARIABLE, f);
        }
        c.output().unwrap()
    };
    let (whole, cut) = (dir.join("whole"), dir.join("cut"));
    assert!(run(&whole, None).status.success());
    assert!(
        !run(&cut, Some("2,abort")).status.success(),
        "the run ended before its second checkpoint"
    );
    let resumed = talus()
        .args(["run", "--resume"])
        .arg(&cut)
        .output()
        .unwrap();
    assert!(
        resumed.status.success(),
        "{}",
        String::from_utf8_lossy(&resumed.stderr)
    );
    for file in ["series.csv", "final.csv"] {
        assert_eq!(
            std::fs::read(whole.join(file)).unwrap(),
            std::fs::read(cut.join(file)).unwrap(),
            "{engine}: {file} after resuming"
        );
    }
}

/// The fixture case copied into `dir` (so that `talus reference` may store
/// its runs beside it).
fn mixture_case(dir: &Path) -> PathBuf {
    let case = dir.join("mixture-impacts");
    std::fs::create_dir(&case).unwrap();
    for file in ["scenario.toml", "spheres.csv"] {
        std::fs::copy(
            common::repo()
                .join("tests/fixtures/mixture-impacts")
                .join(file),
            case.join(file),
        )
        .unwrap();
    }
    case
}

/// The three impacts' restitutions and the pair's momentum balance, from
/// the final velocities (every contact has ended by then), the momentum to
/// `momentum_relative` of the heavy sphere's.
fn check_impacts(s: &Scenario, record: &RunRecord, momentum_relative: f64, who: &str) {
    let v = |id: usize| common::final_velocity(record, id);
    let v0 = |id: usize| s.spheres[id].velocity_m_s;
    // Pair: separation over approach speed along x.
    let pair = (v(1).x - v(0).x) / (v0(0).x - v0(1).x);
    let light_floor = v(2).z / -v0(2).z;
    let heavy_floor = v(3).z / -v0(3).z;
    eprintln!(
        "{who}: e pair {pair:.5}, light-floor {light_floor:.5}, heavy-floor {heavy_floor:.5}"
    );
    for (what, measured, expected) in [
        ("light-heavy pair (its [[material_pairs]] entry)", pair, 0.6),
        ("light on the floor (the floor's own)", light_floor, 0.9),
        (
            "heavy on the floor (its [[material_pairs]] entry)",
            heavy_floor,
            0.3,
        ),
    ] {
        assert!(
            (measured - expected).abs() < 2e-3,
            "{who}: {what}: restitution {measured}, expected {expected}"
        );
    }
    // Momentum along x of spheres of masses 1 : 1000: the per-sphere masses.
    let (m0, m1) = (s.mass_kg(0), s.mass_kg(1));
    approx::assert_relative_eq!(m1 / m0, 1000.0, max_relative = 1e-12);
    let before = m0 * v0(0).x + m1 * v0(1).x;
    let after = m0 * v(0).x + m1 * v(1).x;
    assert!(
        (after - before).abs() < momentum_relative * (m1 * 0.5),
        "{who}: momentum {before} before, {after} after"
    );
}

/// Hertz with the light material's compliance and the heavy one's, the
/// reduced mass of the two, and e = 0.6: the contact time LIGGGHTS' damped
/// law gives (tests/common/impact.rs integrates it apart from the engines).
fn check_pair_contact_time(s: &Scenario, record: &RunRecord, relative: f64, who: &str) {
    let (light, heavy) = (&s.particle_materials[0], &s.particle_materials[1]);
    assert_eq!(
        (light.name.as_str(), heavy.name.as_str()),
        ("light", "heavy")
    );
    let compliance = |m: &talus::physics::material::Material| {
        (1.0 - m.poisson_ratio.powi(2)) / m.youngs_modulus_pa
    };
    let e_star = 1.0 / (compliance(light) + compliance(heavy));
    let (m0, m1) = (s.mass_kg(0), s.mass_kg(1));
    let (contact_time, e) = impact::damped_hertz(m0 * m1 / (m0 + m1), 1e-3, e_star, 0.6, 1.0);
    assert!((e - 0.6).abs() < 1e-6);
    let measured = impact::impact(&impact::overlaps(record, impact::pair_overlap, &[0, 1]));
    let error = (measured.contact_time_s - contact_time).abs() / contact_time;
    assert!(
        error < relative,
        "{who}: pair contact {:.6e} s, damped Hertz {contact_time:.6e} s",
        measured.contact_time_s
    );
}

#[test]
fn each_contact_of_a_mixture_follows_its_pair_on_every_engine() {
    let dir = tempfile::tempdir().unwrap();
    let s = common::load(&mixture_case(dir.path()).join("scenario.toml"));
    assert_eq!(s.particle_materials.len(), 2);
    assert_eq!(s.sphere_materials, vec![0, 1, 0, 1]);
    let cpu = common::run_cpu(&s);
    check_impacts(&s, &cpu, 1e-9, "cpu");
    check_pair_contact_time(&s, &cpu, 5e-3, "cpu");
    if let Some(gpu) = common::run_gpu(&s) {
        // f32: the heavy sphere (0.5 m/s, ulp 6e-8) takes about 1000
        // increments of 1.6e-6 m/s over the contact, each rounded: a
        // random walk of some 1e-6 m/s, 2e-6 of its speed; 2e-5 allows
        // for a systematic part (measured: 3.6e-6 on lavapipe).
        check_impacts(&s, &gpu, 2e-5, "gpu");
        check_pair_contact_time(&s, &gpu, 5e-3, "gpu");
    }
}

/// The numbers after `peratomtypepair N` on the line of `property`.
fn liggghts_pair_table(script: &str, property: &str) -> Vec<f64> {
    let line = script
        .lines()
        .find(|l| l.contains(&format!("{property} peratomtypepair")))
        .unwrap_or_else(|| panic!("no {property} table in {script}"));
    line.split_whitespace()
        .skip_while(|w| *w != "peratomtypepair")
        .skip(2)
        .map(|w| w.parse().unwrap())
        .collect()
}

#[test]
fn liggghts_and_yade_are_given_the_pair_table_and_restitute_it() {
    if !common::reference_codes_present() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let case = mixture_case(dir.path());
    // The exported tables: types 1, 2 the spheres' materials (light, heavy),
    // 3 the floor's; each entry the rule talus applies.
    let export = dir.path().join("export");
    let status = talus()
        .arg("export")
        .arg(case.join("scenario.toml"))
        .args(["--to", "liggghts", "--out"])
        .arg(&export)
        .status()
        .unwrap();
    assert!(status.success());
    let script = std::fs::read_to_string(export.join("in.talus")).unwrap();
    assert!(script.contains("\nhard_particles yes\n"), "{script}");
    let restitution = liggghts_pair_table(&script, "coefficientRestitution");
    let friction = liggghts_pair_table(&script, "coefficientFriction");
    #[rustfmt::skip]
    let expected_e = [0.5, 0.6, 0.9,
                      0.6, 0.8, 0.3,
                      0.9, 0.3, 0.9];
    #[rustfmt::skip]
    let expected_mu = [0.5, 0.3, 0.5,
                       0.3, 0.4, 0.2,
                       0.5, 0.2, 0.5];
    assert_eq!(restitution, expected_e, "{script}");
    assert_eq!(friction, expected_mu, "{script}");
    let data = std::fs::read_to_string(export.join("spheres.data")).unwrap();
    assert!(data.contains("\n3 atom types\n"), "{data}");
    // Atoms: id type diameter density x y z.
    let atoms: Vec<Vec<&str>> = data
        .split("\nAtoms\n\n")
        .nth(1)
        .unwrap()
        .lines()
        .take(4)
        .map(|l| l.split_whitespace().collect())
        .collect();
    for (row, (kind, density)) in
        atoms
            .iter()
            .zip([("1", 2500.0), ("2", 2.5e6), ("1", 2500.0), ("2", 2.5e6)])
    {
        assert_eq!(row[1], kind, "{row:?}");
        assert_eq!(row[3].parse::<f64>().unwrap(), density, "{row:?}");
    }

    // Both codes run it; what they did is read back and judged as talus's.
    run_both_codes(&case, dir.path());
    let s = common::load(&case.join("scenario.toml"));
    for code in [Code::Liggghts, Code::Yade] {
        let r = reference::load(&s, code).unwrap_or_else(|e| panic!("{}: {e}", code.name()));
        // Both dump 17 digits: f64 throughout.
        check_impacts(&s, &r.record, 1e-6, code.name());
        if code == Code::Liggghts {
            // The same damped law as talus; YADE's viscous damping is
            // another law (about 1 % longer contacts: references.rs).
            check_pair_contact_time(&s, &r.record, 5e-3, code.name());
        }
    }
    // A sphere's material is part of the setup: with only the material
    // column changed (sphere 3 now light), the stored runs are stale.
    let csv = case.join("spheres.csv");
    let text = std::fs::read_to_string(&csv).unwrap();
    std::fs::write(&csv, text.replace("-0.2,heavy", "-0.2,light")).unwrap();
    let changed = common::load(&case.join("scenario.toml"));
    assert_eq!(changed.sphere_materials, vec![0, 1, 0, 0]);
    for code in [Code::Liggghts, Code::Yade] {
        let Err(e) = reference::load(&changed, code) else {
            panic!("{}: a stale reference was accepted", code.name());
        };
        assert!(e.to_string().contains("stale"), "{}: {e}", code.name());
    }
}

/// The free surface (mean top of the 5 % highest spheres) of a final state.
fn bed_height_m(record: &RunRecord) -> f64 {
    let spheres: Vec<_> = record.final_state.spheres.iter().map(|(_, s)| *s).collect();
    talus::metrics::bed::free_surface_m(&spheres).unwrap()
}

/// A pour settled with every sphere kept: none lost or gone, kinetic energy
/// under the packing cases' 1e-6 J.
fn check_settled(record: &RunRecord, n: usize, who: &str) {
    let last = record.samples.last().unwrap();
    assert_eq!(record.final_state.spheres.len(), n, "{who}: spheres kept");
    assert_eq!(last.n_lost, 0, "{who}");
    assert!(last.kinetic_energy_j() < 1e-6, "{who}: {last:?}");
}

#[test]
fn a_glass_steel_pour_settles_alike_in_both_engines_liggghts_and_yade() {
    let dir = tempfile::tempdir().unwrap();
    let case = dir.path().join("glass-steel-pour");
    std::fs::create_dir(&case).unwrap();
    std::fs::copy(
        common::repo().join("tests/fixtures/glass-steel-pour/scenario.toml"),
        case.join("scenario.toml"),
    )
    .unwrap();
    let path = case.join("scenario.toml");
    let s = common::load(&path);
    // Two groups of 150: glass first, then steel inserted above it.
    assert_eq!(s.particle_materials.len(), 2);
    assert!(s.sphere_materials[..150].iter().all(|&m| m == 0));
    assert!(s.sphere_materials[150..].iter().all(|&m| m == 1));
    // Steel is 7800 / 2500 times as dense as glass.
    let ratio = |id: usize| s.mass_kg(id) / s.spheres[id].radius_m.powi(3);
    approx::assert_relative_eq!(ratio(150) / ratio(0), 7800.0 / 2500.0, max_relative = 1e-12);
    let mut heights = Vec::new();
    let cpu = common::run_cpu(&s);
    check_settled(&cpu, 300, "cpu");
    heights.push(("cpu", bed_height_m(&cpu)));
    if let Some(gpu) = common::run_gpu(&s) {
        check_settled(&gpu, 300, "gpu");
        heights.push(("gpu", bed_height_m(&gpu)));
    }

    // The resumed CPU run is the uninterrupted one to the bit: a checkpoint
    // carries each sphere's material through the re-sorts.
    check_resume_is_exact("cpu", &path, "10", dir.path());

    if common::reference_codes_present() {
        run_both_codes(&case, dir.path());
        for code in [Code::Liggghts, Code::Yade] {
            let r = reference::load(&s, code).unwrap_or_else(|e| panic!("{}: {e}", code.name()));
            check_settled(&r.record, 300, code.name());
            heights.push((code.name(), bed_height_m(&r.record)));
        }
    }
    // One realization each: the free surface of a 300-sphere bed moves by
    // about one percent between realizations (packing-small's 16 runs per
    // code: 2.2 % detectable at 16, so σ ≈ 1.6 %); 5 % is three of those.
    let cpu_height = heights[0].1;
    eprintln!("bed heights (m): {heights:?}");
    for (who, h) in &heights {
        assert!(
            (h - cpu_height).abs() < 0.05 * cpu_height,
            "{who}: bed height {h} m against the CPU engine's {cpu_height} m"
        );
    }
}

#[test]
fn a_resumed_gpu_mixture_keeps_each_spheres_material() {
    if common::gpu().is_none() {
        return;
    }
    // Four spheres: no contention in the GPU's atomics, so the run is
    // reproducible and the resumed one must match it exactly; the material
    // travels in the state a checkpoint saves (cell_status).
    let dir = tempfile::tempdir().unwrap();
    let path = mixture_case(dir.path()).join("scenario.toml");
    // Its second checkpoint (every 50 samples of 10 µs) is at 1 ms, within
    // the heavy sphere's floor contact (0.1 ms to 2.0 ms).
    check_resume_is_exact("gpu", &path, "50", dir.path());
}

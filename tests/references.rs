//! The stored LIGGGHTS and YADE references (reference/<case>/<code>/): they
//! are current (made from today's scenario and initial spheres) and the
//! impact references reproduce Hertz theory in both codes, which shows that
//! the exported contact laws and walls match (see common/impact.rs).

mod common;

use common::impact;
use talus::refcodes::reference::{self, Reference};
use talus::refcodes::Code;

fn stored(case: &str, code: Code) -> (talus::scenario::Scenario, Reference) {
    let s = common::load(&common::reference_scenario(case));
    let r = reference::load(&s, code).unwrap_or_else(|e| panic!("{case}/{}: {e}", code.name()));
    (s, r)
}

#[test]
fn liggghts_elastic_impacts_match_hertz() {
    let (s, r) = stored("collision-pair-elastic", Code::Liggghts);
    impact::check_elastic_pair(&s, &r.record);
    impact::check_elastic_wall(&s, &r.record);
}

#[test]
fn yade_elastic_impacts_match_hertz() {
    let (s, r) = stored("collision-pair-elastic", Code::Yade);
    impact::check_elastic_pair(&s, &r.record);
    impact::check_elastic_wall(&s, &r.record);
}

/// LIGGGHTS runs the damped law talus runs: the same contact times.
#[test]
fn liggghts_damped_impacts_restitute_e_and_last_the_damped_hertz_time() {
    let (s, r) = stored("collision-pair", Code::Liggghts);
    impact::check_damped(&s, &r.record);
    impact::check_damped_contact_times(&s, &r.record);
}

#[test]
fn yade_damped_impacts_restitute_e() {
    let (s, r) = stored("collision-pair", Code::Yade);
    impact::check_damped(&s, &r.record);
}

/// Every case's stored runs: K realizations per code for an ensemble case
/// (thresholds.toml's `realizations`), each made from its own initial cloud
/// (realization k's; its t = 0 row has that cloud's energies), complete to
/// the scenario's end.
#[test]
fn every_stored_reference_is_current_and_complete() {
    let thresholds = talus::validate::thresholds::Thresholds::load(
        &common::repo().join("reference/thresholds.toml"),
    )
    .unwrap();
    for (case, rules) in &thresholds.cases {
        let storage = reference::Storage::of(rules.realizations);
        for code in Code::ALL {
            let mut clouds = std::collections::BTreeSet::new();
            for k in 0..rules.stored(code) {
                let s = talus::scenario::Scenario::load(
                    &common::reference_scenario(case),
                    talus::scenario::LoadOptions {
                        realization: k,
                        ..Default::default()
                    },
                )
                .unwrap();
                let r = reference::load_in(&s, code, storage)
                    .unwrap_or_else(|e| panic!("{case}/{} #{k}: {e}", code.name()));
                let m = &r.meta;
                eprintln!(
                    "{case}/{} #{k}: {} steps in {:.1} s ({}), final kinetic energy {:.4e} J, {} contacts, {} spheres",
                    code.name(),
                    m.steps,
                    m.wall_time_s,
                    m.version,
                    r.record.samples.last().unwrap().kinetic_energy_j(),
                    r.record.samples.last().unwrap().n_contacts,
                    r.record.final_state.spheres.len(),
                );
                assert_eq!(m.realization, k);
                assert_eq!(m.steps, s.run.steps);
                assert_eq!(m.dt_s, s.run.dt_s);
                let expected_rows = s.run.steps / s.output.sample_every_steps + 1;
                assert_eq!(
                    r.record.samples.len() as u64,
                    expected_rows,
                    "{case}/{}",
                    code.name()
                );
                // Its t = 0 row is the cloud talus gave it (initial.csv):
                // the same spheres, potential and kinetic energy.
                let first = &r.record.samples[0];
                let density = s.particle_materials[0].density_kg_m3;
                assert_eq!(s.particle_materials.len(), 1, "{case}: one material");
                let mass = |b: &talus::physics::sphere::Sphere| {
                    talus::scenario::sphere_mass_kg(b.radius_m, density)
                };
                let pe: f64 = s
                    .spheres
                    .iter()
                    .map(|b| -mass(b) * s.gravity_m_s2.dot(&(b.position_m - s.domain.min_m)))
                    .sum();
                let ke: f64 = s
                    .spheres
                    .iter()
                    .map(|b| 0.5 * mass(b) * b.velocity_m_s.norm_squared())
                    .sum();
                let what = format!("{case}/{} #{k} at t = 0", code.name());
                assert_eq!(first.t_s, 0.0, "{what}");
                assert_eq!(first.n_spheres as usize, s.spheres.len(), "{what}");
                assert!(
                    (first.pe_grav_j - pe).abs() <= 1e-5 * pe.abs() + 1e-15,
                    "{what}: potential energy {} J, the cloud's {pe} J",
                    first.pe_grav_j
                );
                assert!(
                    (first.ke_trans_j - ke).abs() <= 1e-5 * ke + 1e-12,
                    "{what}: kinetic energy {} J, the cloud's {ke} J",
                    first.ke_trans_j
                );
                clouds.insert(m.initial_csv_sha256.clone());
            }
            assert_eq!(
                clouds.len(),
                rules.stored(code) as usize,
                "{case}/{}: every realization starts from a cloud of its own",
                code.name()
            );
        }
    }
}

/// All stored references together stay under 25 MB (issue #22): an
/// ensemble keeps what the metrics need, compressed.
#[test]
fn the_stored_references_fit_the_repository() {
    fn size(dir: &std::path::Path) -> u64 {
        std::fs::read_dir(dir)
            .unwrap()
            .map(|e| {
                let e = e.unwrap();
                if e.file_type().unwrap().is_dir() {
                    size(&e.path())
                } else {
                    e.metadata().unwrap().len()
                }
            })
            .sum()
    }
    let bytes = size(&common::repo().join("reference"));
    eprintln!("reference/: {:.1} MB", bytes as f64 / 1e6);
    assert!(bytes < 25_000_000, "reference/ holds {bytes} bytes");
}

/// Energy conservation in the references: max |E(t) − E(0)| / E(0) of the
/// elastic frictionless case, which both codes integrate with an O(dt²)
/// scheme at the talus time step.
#[test]
fn elastic_references_conserve_energy() {
    for code in Code::ALL {
        let (_, r) = stored("energy-elastic", code);
        let e0 = r.record.samples[0].total_energy_j();
        let drift = r
            .record
            .samples
            .iter()
            .map(|s| (s.total_energy_j() - e0).abs() / e0)
            .fold(0.0, f64::max);
        eprintln!(
            "energy-elastic/{}: max relative energy drift {drift:.3e}",
            code.name()
        );
        assert!(drift < 1e-3, "{}: drift {drift:e}", code.name());
    }
}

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

#[test]
fn liggghts_damped_impacts_restitute_e() {
    let (s, r) = stored("collision-pair", Code::Liggghts);
    impact::check_damped(&s, &r.record);
}

#[test]
fn yade_damped_impacts_restitute_e() {
    let (s, r) = stored("collision-pair", Code::Yade);
    impact::check_damped(&s, &r.record);
}

#[test]
fn every_stored_reference_is_current_and_complete() {
    for case in [
        "collision-pair",
        "collision-pair-elastic",
        "energy-elastic",
        "packing-poly",
        "hopper-poly",
    ] {
        for code in Code::ALL {
            let (s, r) = stored(case, code);
            let m = &r.meta;
            eprintln!(
                "{case}/{}: {} steps in {:.1} s ({}), final kinetic energy {:.4e} J, {} contacts, {} spheres",
                code.name(),
                m.steps,
                m.wall_time_s,
                m.version,
                r.record.samples.last().unwrap().kinetic_energy_j(),
                r.record.samples.last().unwrap().n_contacts,
                r.record.final_state.spheres.len(),
            );
            assert_eq!(m.steps, s.run.steps);
            assert_eq!(m.dt_s, s.run.dt_s);
            let expected_rows = s.run.steps / s.output.sample_every_steps + 1;
            assert_eq!(
                r.record.samples.len() as u64,
                expected_rows,
                "{case}/{}",
                code.name()
            );
        }
    }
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

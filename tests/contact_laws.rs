//! The other contact laws on the head-on impacts, on the CPU engine and
//! (when there is an adapter) the GPU engine: Hooke against the damped
//! linear oscillator, relaxation against momentum conservation and its
//! defining property (overlaps removed, approach velocity absorbed).

mod common;

use talus::record::RunRecord;
use talus::scenario::Scenario;

/// Runs of a scenario on every engine available.
fn on_every_engine(s: &Scenario) -> Vec<(&'static str, RunRecord)> {
    let mut runs = vec![("cpu", common::run_cpu(s))];
    if let Some(record) = common::run_gpu(s) {
        runs.push(("gpu", record));
    }
    runs
}

const HOOKE: &str = "kind = \"hooke\"\ncharacteristic_velocity_m_s = 1.0";

/// First contact start and end from the sample rows (no interpolation: the
/// rows are one time step apart, 1/1000 of a contact).
fn contact_interval(record: &RunRecord, count: impl Fn(&talus::record::Sample) -> u64) -> f64 {
    let s = &record.samples;
    let start = s.iter().position(|x| count(x) > 0).unwrap();
    let end = start + s[start..].iter().position(|x| count(x) == 0).unwrap();
    s[end].t_s - s[start].t_s
}

#[test]
fn hooke_impacts_follow_the_damped_linear_oscillator() {
    for (case, e) in [("collision-pair", 0.5), ("collision-pair-elastic", 1.0)] {
        let dir = tempfile::tempdir().unwrap();
        let path = common::variant(case, dir.path(), &[("kind = \"hertz-mindlin\"", HOOKE)]);
        let s = common::load(&path);
        for (engine, record) in on_every_engine(&s) {
            let m = &s.particle_materials[0];
            let e_star = m.youngs_modulus_pa / (2.0 * (1.0 - m.poisson_ratio.powi(2)));
            let mass = m.density_kg_m3 * 4.0 / 3.0 * std::f64::consts::PI * 0.002f64.powi(3);
            for (m_eff, r_eff, n) in [(mass / 2.0, 0.001_f64, 0), (mass, 0.002, 1)] {
                // LIGGGHTS' Hooke stiffness is the one whose elastic impact at
                // v_c (1 m/s here) reaches Hertz's peak overlap: ½ kn δ² =
                // ½ m* v_c² with δ = Hertz's δ_max. Then the oscillator's
                // damped half period with ζ² = ln²e / (ln²e + π²).
                let hertz = talus::metrics::impact::hertz_impact(m_eff, r_eff, e_star, 1.0);
                let kn = m_eff / hertz.peak_overlap_m.powi(2);
                let ln_e = f64::ln(e);
                let zeta_sq = ln_e * ln_e / (ln_e * ln_e + std::f64::consts::PI.powi(2));
                let t_c = std::f64::consts::PI / ((kn / m_eff) * (1.0 - zeta_sq)).sqrt();
                let measured = if n == 0 {
                    contact_interval(&record, |x| x.n_contacts)
                } else {
                    contact_interval(&record, |x| x.n_wall_contacts)
                };
                assert!(
                    (measured - t_c).abs() <= 2.0 * s.run.dt_s,
                    "{engine}, {case}, contact {n}: {measured} vs {t_c}"
                );
            }
            let pair = common::final_velocity(&record, 1).x - common::final_velocity(&record, 0).x;
            assert!(
                (pair - e).abs() <= 1e-3,
                "{engine}, {case}: pair restitution {pair}"
            );
            assert!(
                (common::final_velocity(&record, 2).z - e).abs() <= 1e-3,
                "{engine}, {case}: wall restitution"
            );
        }
    }
}

#[test]
fn relaxation_absorbs_the_approach_and_removes_the_overlap() {
    let dir = tempfile::tempdir().unwrap();
    let path = common::variant(
        "collision-pair",
        dir.path(),
        &[(
            "kind = \"hertz-mindlin\"",
            "kind = \"relaxation\"\niterations = 8\nrelaxation_factor = 1.0",
        )],
    );
    let s = common::load(&path);
    let record = common::run_cpu(&s);
    let (v0, v1, v2) = (
        common::final_velocity(&record, 0),
        common::final_velocity(&record, 1),
        common::final_velocity(&record, 2),
    );
    // Equal masses, equal shares of each correction: momentum is conserved,
    // and the head-on approach ends in rest (no elastic rebound).
    assert!((v0 + v1).norm() < 1e-12, "momentum {:?}", v0 + v1);
    assert!(v0.norm() < 1e-9 && v1.norm() < 1e-9, "{v0:?} {v1:?}");
    assert!(v2.norm() < 1e-9, "the sphere stops on the floor: {v2:?}");
    // A single contact is resolved exactly by a full projection.
    let last = record.samples.last().unwrap();
    assert!(
        last.overlap_max_rel < 1e-9,
        "overlap {}",
        last.overlap_max_rel
    );
    let x = |id: usize| record.final_state.spheres[id].1.position_m;
    assert!(
        ((x(0) - x(1)).norm() - 0.004).abs() < 1e-9,
        "the pair is left touching"
    );
    assert!(
        (x(2).z - 0.002).abs() < 1e-9,
        "the sphere rests on the floor"
    );
}

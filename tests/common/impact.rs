//! Head-on impacts against Hertz theory (no fitted numbers): contact time
//! t_c = 2.868 (m*²/(R* E*² v))^(1/5) and peak overlap
//! δ_max = (15 m* v²/(16 E* √R*))^(2/5) for e = 1; restitution = e for e = 0.5.
//! The reference cases hold a sphere pair (ids 0, 1) closing at 1 m/s along x
//! and a sphere (id 2) falling on the floor z = 0 at 1 m/s. Shared by the
//! CPU and GPU engines' tests.

use talus::engine::driver::RunRecord;
use talus::metrics::impact::{first_impact, hertz_impact, overlap_history, Impact};
use talus::scenario::Scenario;

pub use talus::metrics::impact::{floor_overlap as wall_overlap, pair_overlap};

/// Overlap history of one contact, as (t, δ) from the trajectories.
pub fn overlaps(
    record: &RunRecord,
    overlap: impl Fn(&[&talus::spheres::Sphere]) -> f64,
    ids: &[usize],
) -> Vec<(f64, f64)> {
    overlap_history(&record.trajectories, ids, overlap)
}

pub fn impact(series: &[(f64, f64)]) -> Impact {
    first_impact(series).expect("a contact starts and ends within the run")
}

pub fn hertz(m_eff: f64, r_eff: f64, e_eff: f64, v: f64) -> Impact {
    hertz_impact(m_eff, r_eff, e_eff, v)
}

pub fn material(s: &Scenario) -> (f64, f64) {
    let m = &s.particle_material;
    let e_star = m.youngs_modulus_pa / (2.0 * (1.0 - m.poisson_ratio.powi(2)));
    let mass = m.density_kg_m3 * 4.0 / 3.0 * std::f64::consts::PI * s.spheres[0].radius_m.powi(3);
    (e_star, mass)
}

pub fn within(measured: f64, expected: f64, relative: f64, what: &str) {
    let error = (measured - expected).abs() / expected;
    eprintln!("{what}: measured {measured:.6e}, theory {expected:.6e}, relative error {error:.2e}");
    assert!(error <= relative, "{what}: measured {measured:e}, theory {expected:e}, relative error {error:.2e} > {relative:e}");
}

/// The e = 1 pair against Hertz: contact time and peak overlap within
/// 0.5 %, rebound speed within 1e-3.
pub fn check_elastic_pair(s: &Scenario, record: &RunRecord) {
    let (e_star, mass) = material(s);
    let r = s.spheres[0].radius_m;
    let theory = hertz(mass / 2.0, r / 2.0, e_star, 1.0);
    let measured = impact(&overlaps(record, pair_overlap, &[0, 1]));
    within(
        measured.contact_time_s,
        theory.contact_time_s,
        5e-3,
        "pair contact time",
    );
    within(
        measured.peak_overlap_m,
        theory.peak_overlap_m,
        5e-3,
        "pair peak overlap",
    );
    let rebound = super::final_velocity(record, 1).x - super::final_velocity(record, 0).x;
    within(rebound, 1.0, 1e-3, "pair restitution (e = 1)");
}

/// The e = 1 sphere–wall impact: a wall is a sphere of infinite radius and
/// mass, R* = r, m* = m.
pub fn check_elastic_wall(s: &Scenario, record: &RunRecord) {
    let (e_star, mass) = material(s);
    let theory = hertz(mass, s.spheres[2].radius_m, e_star, 1.0);
    let measured = impact(&overlaps(record, wall_overlap, &[2]));
    within(
        measured.contact_time_s,
        theory.contact_time_s,
        5e-3,
        "wall contact time",
    );
    within(
        measured.peak_overlap_m,
        theory.peak_overlap_m,
        5e-3,
        "wall peak overlap",
    );
    within(
        super::final_velocity(record, 2).z,
        1.0,
        1e-3,
        "wall restitution (e = 1)",
    );
}

/// The e = 0.5 impacts: both contacts end within the run, restitution
/// within 1e-3 of e.
pub fn check_damped(s: &Scenario, record: &RunRecord) {
    let e = s.particle_material.restitution;
    assert_eq!(e, 0.5);
    impact(&overlaps(record, pair_overlap, &[0, 1]));
    impact(&overlaps(record, wall_overlap, &[2]));
    let pair = super::final_velocity(record, 1).x - super::final_velocity(record, 0).x;
    let wall = super::final_velocity(record, 2).z;
    eprintln!("restitution for e = {e}: pair {pair:.6}, wall {wall:.6}");
    assert!((pair - e).abs() <= 1e-3, "pair restitution {pair}");
    assert!((wall - e).abs() <= 1e-3, "wall restitution {wall}");
}

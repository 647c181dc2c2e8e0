//! Head-on impacts against Hertz theory (no fitted numbers): contact time
//! t_c = 2.9433 δ_max / v and peak overlap δ_max = (15 m* v²/(16 E* √R*))^(2/5)
//! for e = 1; restitution = e for e = 0.5.
//! The reference cases hold a sphere pair (ids 0, 1) closing at 1 m/s along x
//! and a sphere (id 2) falling on the floor z = 0 at 1 m/s. Shared by the
//! CPU and GPU engines' tests.

use talus::metrics::impact::{first_impact, hertz_impact, overlap_history, Impact};
use talus::record::RunRecord;
use talus::scenario::Scenario;

pub use talus::metrics::impact::{floor_overlap as wall_overlap, pair_overlap};

/// Overlap history of one contact, as (t, δ) from the trajectories.
pub fn overlaps(
    record: &RunRecord,
    overlap: impl Fn(&[&talus::physics::sphere::Sphere]) -> f64,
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
    let m = &s.particle_materials[0];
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

/// The damped Hertz impact of LIGGGHTS' law (what talus runs), integrated
/// here apart from any engine: m* δ'' = −(4/3) E* √R* δ^(3/2) − γ δ' with
/// γ = −2 √(5/6) β √(S_n m*), S_n = 2 E* √(R* δ), β = ln e / √(ln² e + π²),
/// from first touch at closing speed v until δ returns to 0 (RK4 with
/// h = 1 ns, the end by linear interpolation; h = 0.5 ns changes t_c by
/// < 1e-8 relative). Returns (contact time, restitution).
pub fn damped_hertz(m_eff: f64, r_eff: f64, e_eff: f64, e: f64, v: f64) -> (f64, f64) {
    let ln_e = e.ln();
    let beta = ln_e / (ln_e * ln_e + std::f64::consts::PI.powi(2)).sqrt();
    let acceleration = |d: f64, u: f64| {
        if d <= 0.0 {
            return 0.0;
        }
        let s_n = 2.0 * e_eff * (r_eff * d).sqrt();
        let gamma = -2.0 * (5.0f64 / 6.0).sqrt() * beta * (s_n * m_eff).sqrt();
        (-4.0 / 3.0 * e_eff * r_eff.sqrt() * d.powf(1.5) - gamma * u) / m_eff
    };
    let h = 1e-9;
    let (mut d, mut u, mut t) = (0.0f64, v, 0.0f64);
    loop {
        let (k1d, k1u) = (u, acceleration(d, u));
        let (k2d, k2u) = (
            u + 0.5 * h * k1u,
            acceleration(d + 0.5 * h * k1d, u + 0.5 * h * k1u),
        );
        let (k3d, k3u) = (
            u + 0.5 * h * k2u,
            acceleration(d + 0.5 * h * k2d, u + 0.5 * h * k2u),
        );
        let (k4d, k4u) = (u + h * k3u, acceleration(d + h * k3d, u + h * k3u));
        let dn = d + h / 6.0 * (k1d + 2.0 * k2d + 2.0 * k3d + k4d);
        let un = u + h / 6.0 * (k1u + 2.0 * k2u + 2.0 * k3u + k4u);
        if dn <= 0.0 && t > 0.0 {
            let f = d / (d - dn);
            return (t + f * h, -(u + f * (un - u)) / v);
        }
        (d, u, t) = (dn, un, t + h);
        assert!(t < 1.0, "the damped contact ends");
    }
}

/// The damped contact times (pair and wall) of LIGGGHTS' law, for the
/// collision-pair scenario.
pub fn damped_theory(s: &Scenario) -> (f64, f64) {
    let (e_star, mass) = material(s);
    let e = s.particle_materials[0].restitution;
    let pair = damped_hertz(mass / 2.0, s.spheres[0].radius_m / 2.0, e_star, e, 1.0);
    let wall = damped_hertz(mass, s.spheres[2].radius_m, e_star, e, 1.0);
    (pair.0, wall.0)
}

/// The e = 0.5 contacts last what LIGGGHTS' damped Hertz law gives, within
/// 0.5 % (YADE's viscous damping is another law: about 1 % longer).
pub fn check_damped_contact_times(s: &Scenario, record: &RunRecord) {
    let (pair, wall) = damped_theory(s);
    let measured_pair = impact(&overlaps(record, pair_overlap, &[0, 1]));
    let measured_wall = impact(&overlaps(record, wall_overlap, &[2]));
    within(
        measured_pair.contact_time_s,
        pair,
        5e-3,
        "damped pair contact time",
    );
    within(
        measured_wall.contact_time_s,
        wall,
        5e-3,
        "damped wall contact time",
    );
}

/// The e = 0.5 impacts: both contacts end within the run, restitution
/// within 1e-3 of e.
pub fn check_damped(s: &Scenario, record: &RunRecord) {
    let e = s.particle_materials[0].restitution;
    assert_eq!(e, 0.5);
    impact(&overlaps(record, pair_overlap, &[0, 1]));
    impact(&overlaps(record, wall_overlap, &[2]));
    let pair = super::final_velocity(record, 1).x - super::final_velocity(record, 0).x;
    let wall = super::final_velocity(record, 2).z;
    eprintln!("restitution for e = {e}: pair {pair:.6}, wall {wall:.6}");
    assert!((pair - e).abs() <= 1e-3, "pair restitution {pair}");
    assert!((wall - e).abs() <= 1e-3, "wall restitution {wall}");
}

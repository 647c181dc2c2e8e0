//! Energy conservation of elastic, frictionless spheres: velocity Verlet
//! keeps total energy to O(dt²), so the drift must be small and fall about
//! sixteen-fold when dt falls four-fold.

mod common;

use talus::record::Sample;

fn max_relative_drift(samples: &[Sample]) -> f64 {
    let e0 = samples[0].total_energy_j();
    samples
        .iter()
        .map(|s| (s.total_energy_j() - e0).abs() / e0)
        .fold(0.0, f64::max)
}

#[test]
fn energy_elastic_drift_is_small_and_second_order() {
    let coarse = common::load(&common::reference_scenario("energy-elastic"));
    assert_eq!(coarse.run.dt_s, 2e-5);
    let coarse_record = common::run_cpu(&coarse);
    // Spheres did collide with each other and with the walls.
    assert!(coarse_record.samples.iter().any(|s| s.n_contacts > 0));
    assert!(coarse_record.samples.iter().any(|s| s.n_wall_contacts > 0));
    let coarse_drift = max_relative_drift(&coarse_record.samples);

    let dir = tempfile::tempdir().unwrap();
    let fine_path = common::variant(
        "energy-elastic",
        dir.path(),
        &[("dt_s = 2.0e-5", "dt_s = 5.0e-6")],
    );
    let fine = common::load(&fine_path);
    assert_eq!(
        fine.spheres, coarse.spheres,
        "same spheres at both time steps"
    );
    let fine_drift = max_relative_drift(&common::run_cpu(&fine).samples);

    eprintln!("energy drift: {coarse_drift:.3e} at dt = 2e-5 s, {fine_drift:.3e} at dt = 5e-6 s");
    assert!(coarse_drift <= 5e-4, "drift {coarse_drift:e} at dt = 2e-5");
    assert!(fine_drift <= 3e-5, "drift {fine_drift:e} at dt = 5e-6");
    // Second order gives 16; first order would give 4.
    assert!(
        coarse_drift / fine_drift >= 8.0,
        "drift ratio {}",
        coarse_drift / fine_drift
    );
}

//! Energy of a run from its series.

use crate::record::Sample;

/// max |E(t) − E(0)| / E(0) of the total energy (kinetic + gravitational +
/// elastic), the drift of a conservative run.
pub fn max_relative_drift(samples: &[Sample]) -> f64 {
    let Some(first) = samples.first() else {
        return 0.0;
    };
    let e0 = first.total_energy_j();
    samples
        .iter()
        .map(|s| (s.total_energy_j() - e0).abs() / e0.abs())
        .fold(0.0, f64::max)
}

/// The drift at every sample, as (t, (E(t) − E(0)) / E(0)).
pub fn relative_drift_series(samples: &[Sample]) -> Vec<(f64, f64)> {
    let e0 = samples.first().map_or(1.0, |s| s.total_energy_j());
    samples
        .iter()
        .map(|s| (s.t_s, (s.total_energy_j() - e0) / e0.abs()))
        .collect()
}

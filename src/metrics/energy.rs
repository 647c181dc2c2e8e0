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

/// The time the kinetic energy (translational + rotational) takes to fall
/// from its peak to `fraction` of the peak: from the peak sample to the
/// first later sample below the threshold, interpolated linearly in ln E
/// between that sample and the one before it (exact for an exponential
/// decay). `None` if the series never falls that far after its peak, or its
/// peak is not positive.
///
/// A cooling granular gas loses its kinetic energy in collisions, each
/// taking a share set by the restitution and the friction, so this time
/// responds directly to both; a settled bed's end state hardly does.
pub fn decay_time_s(samples: &[Sample], fraction: f64) -> Option<f64> {
    let (peak_index, peak) = samples
        .iter()
        .enumerate()
        .map(|(i, s)| (i, s.kinetic_energy_j()))
        .fold(None, |best: Option<(usize, f64)>, (i, e)| match best {
            Some((_, b)) if b >= e => best,
            _ => Some((i, e)),
        })?;
    // A NaN peak is no peak either.
    if peak.is_nan() || peak <= 0.0 {
        return None;
    }
    let threshold = fraction * peak;
    let after = &samples[peak_index..];
    let below = after
        .iter()
        .position(|s| s.kinetic_energy_j() < threshold)?;
    let (before, at) = (&after[below - 1], &after[below]);
    let (e0, e1) = (before.kinetic_energy_j(), at.kinetic_energy_j());
    let t = if e1 > 0.0 {
        let share = (threshold.ln() - e0.ln()) / (e1.ln() - e0.ln());
        before.t_s + share * (at.t_s - before.t_s)
    } else {
        // Energy exactly zero: no logarithm; the linear crossing.
        before.t_s + (e0 - threshold) / (e0 - e1) * (at.t_s - before.t_s)
    };
    Some(t - samples[peak_index].t_s)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(t_s: f64, ke_j: f64) -> Sample {
        Sample {
            t_s,
            ke_trans_j: 0.75 * ke_j,
            ke_rot_j: 0.25 * ke_j,
            ..Sample::default()
        }
    }

    #[test]
    fn an_exponential_decay_gives_its_half_life_between_samples() {
        // E = E0 exp(−t/τ) sampled every 3 ms: half at τ ln 2 = 6.93 ms,
        // between two samples; ln-interpolation is exact for it.
        let tau_s = 0.01;
        let series: Vec<Sample> = (0..20)
            .map(|i| {
                let t = 0.003 * i as f64;
                sample(t, 0.2 * (-t / tau_s).exp())
            })
            .collect();
        let half = decay_time_s(&series, 0.5).unwrap();
        assert!((half - tau_s * 2f64.ln()).abs() < 1e-12, "{half}");
        let tenth = decay_time_s(&series, 0.1).unwrap();
        assert!((tenth - tau_s * 10f64.ln()).abs() < 1e-12, "{tenth}");
    }

    #[test]
    fn the_decay_is_timed_from_the_peak_not_from_the_start() {
        // A pour: energy rises to a peak at 0.1 s, then falls with τ = 5 ms.
        let series: Vec<Sample> = (0..40)
            .map(|i| {
                let t = 0.005 * i as f64;
                let e = if t <= 0.1 {
                    t * t
                } else {
                    0.01 * (-(t - 0.1) / 0.005).exp()
                };
                sample(t, e)
            })
            .collect();
        let half = decay_time_s(&series, 0.5).unwrap();
        assert!((half - 0.005 * 2f64.ln()).abs() < 1e-12, "{half}");
    }

    #[test]
    fn no_decay_time_without_a_fall_or_without_energy() {
        let rising: Vec<Sample> = (0..5).map(|i| sample(i as f64, i as f64)).collect();
        assert_eq!(decay_time_s(&rising, 0.5), None);
        let still: Vec<Sample> = (0..5).map(|i| sample(i as f64, 0.0)).collect();
        assert_eq!(decay_time_s(&still, 0.5), None);
        let to_zero = vec![sample(0.0, 1.0), sample(1.0, 0.0)];
        assert_eq!(decay_time_s(&to_zero, 0.5), Some(0.5));
    }
}

//! Discharge through an orifice from the series' discharged mass: the flow
//! rate W by least squares over the steady window, and Beverloo's prediction.

use crate::record::Sample;

/// The steady window: samples whose discharged mass lies between these
/// fractions of the final discharged mass. It leaves out the start-up after
/// the gate opens and the tail, and is defined the same way for every engine.
pub const STEADY_FROM: f64 = 0.15;
pub const STEADY_TO: f64 = 0.85;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlowFit {
    pub rate_kg_s: f64,
    /// W t + m0 is the fitted line.
    pub intercept_kg: f64,
    pub window_s: (f64, f64),
    pub points: usize,
}

/// Least-squares slope of discharged mass against time in the steady
/// window; `None` when fewer than 3 samples fall in it.
pub fn flow_rate(samples: &[Sample]) -> Option<FlowFit> {
    let total = samples.last()?.discharged_kg;
    let window: Vec<(f64, f64)> = samples
        .iter()
        .filter(|s| s.discharged_kg >= STEADY_FROM * total && s.discharged_kg <= STEADY_TO * total)
        .map(|s| (s.t_s, s.discharged_kg))
        .collect();
    if window.len() < 3 || total <= 0.0 {
        return None;
    }
    let n = window.len() as f64;
    let mean_t = window.iter().map(|p| p.0).sum::<f64>() / n;
    let mean_m = window.iter().map(|p| p.1).sum::<f64>() / n;
    let sxx: f64 = window.iter().map(|p| (p.0 - mean_t).powi(2)).sum();
    let sxy: f64 = window.iter().map(|p| (p.0 - mean_t) * (p.1 - mean_m)).sum();
    let rate_kg_s = sxy / sxx;
    Some(FlowFit {
        rate_kg_s,
        intercept_kg: mean_m - rate_kg_s * mean_t,
        window_s: (window[0].0, window[window.len() - 1].0),
        points: window.len(),
    })
}

/// Beverloo's law in its common form W = C ρ_b √g (D − k d)^(5/2), with C =
/// 0.58, k = 1.5, for an orifice of hydraulic diameter D = 4A/P (the side of
/// a square orifice, the diameter of a circle), bulk density ρ_b and mean
/// sphere diameter d.
pub fn beverloo_kg_s(
    bulk_density_kg_m3: f64,
    g_m_s2: f64,
    hydraulic_diameter_m: f64,
    d_m: f64,
) -> f64 {
    const C: f64 = 0.58;
    const K: f64 = 1.5;
    let opening = (hydraulic_diameter_m - K * d_m).max(0.0);
    C * bulk_density_kg_m3 * g_m_s2.sqrt() * opening.powf(2.5)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_linear_discharge_gives_its_slope() {
        let samples: Vec<Sample> = (0..=100)
            .map(|k| {
                let t = k as f64 * 0.01;
                Sample {
                    t_s: t,
                    discharged_kg: (0.07 * (t - 0.2)).max(0.0),
                    ..Sample::default()
                }
            })
            .collect();
        let fit = flow_rate(&samples).unwrap();
        assert!((fit.rate_kg_s - 0.07).abs() < 1e-12);
        assert!(fit.window_s.0 > 0.2);
    }

    #[test]
    fn beverloo_of_a_20_mm_orifice() {
        // (20 − 1.5 · 4) mm opening: 0.58 · 1500 · √9.81 · 0.014^2.5 =
        // 870 · 3.132092 · 2.319103e-5, worked by hand.
        let w = beverloo_kg_s(1500.0, 9.81, 0.02, 0.004);
        assert!((w / 0.0631937 - 1.0).abs() < 2e-6, "{w}");
    }
}

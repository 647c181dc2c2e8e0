//! Head-on impacts from trajectories: contact time and peak overlap from the
//! overlap's zero crossings, restitution from the separation speed, and the
//! Hertz theory for e = 1: δ_max = (15 m* v²/(16 E* √R*))^(2/5) and
//! t_c = C δ_max / v, C = 2 ∫₀¹ (1 − x^(5/2))^(−1/2) dx.

use crate::physics::sphere::Sphere;
use crate::record::TrajectoryPoint;

/// The overlap of one contact at every sampled time, as (t, δ).
pub fn overlap_history(
    trajectories: &[TrajectoryPoint],
    ids: &[usize],
    overlap: impl Fn(&[&Sphere]) -> f64,
) -> Vec<(f64, f64)> {
    let mut by_time: Vec<(f64, Vec<(usize, &Sphere)>)> = Vec::new();
    for p in trajectories.iter().filter(|p| ids.contains(&p.id)) {
        match by_time.last_mut() {
            Some((t, v)) if *t == p.t_s => v.push((p.id, &p.sphere)),
            _ => by_time.push((p.t_s, vec![(p.id, &p.sphere)])),
        }
    }
    by_time
        .into_iter()
        .filter(|(_, v)| v.len() == ids.len())
        .map(|(t, mut v)| {
            // In the order of `ids`, whatever order the engine wrote.
            v.sort_by_key(|(id, _)| ids.iter().position(|i| i == id));
            let spheres: Vec<&Sphere> = v.into_iter().map(|(_, s)| s).collect();
            (t, overlap(&spheres))
        })
        .collect()
}

/// δ between two spheres.
pub fn pair_overlap(s: &[&Sphere]) -> f64 {
    s[0].radius_m + s[1].radius_m - (s[0].position_m - s[1].position_m).norm()
}

/// δ of a sphere on the floor z = 0.
pub fn floor_overlap(s: &[&Sphere]) -> f64 {
    s[0].radius_m - s[0].position_m.z
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Impact {
    pub contact_time_s: f64,
    pub peak_overlap_m: f64,
}

/// The first contact in an overlap history: start and end by linear
/// interpolation of the zero crossings; `None` if it does not both start
/// and end within the history.
pub fn first_impact(history: &[(f64, f64)]) -> Option<Impact> {
    let crossing = |k: usize| {
        let ((t0, d0), (t1, d1)) = (history[k], history[k + 1]);
        t0 + (t1 - t0) * d0 / (d0 - d1)
    };
    let start = (0..history.len().saturating_sub(1))
        .find(|&k| history[k].1 <= 0.0 && history[k + 1].1 > 0.0)?;
    let end =
        (start..history.len() - 1).find(|&k| history[k].1 > 0.0 && history[k + 1].1 <= 0.0)?;
    Some(Impact {
        contact_time_s: crossing(end) - crossing(start),
        peak_overlap_m: history[start..=end + 1]
            .iter()
            .map(|s| s.1)
            .fold(0.0, f64::max),
    })
}

/// C = 2 ∫₀¹ (1 − x^(5/2))^(−1/2) dx = (4/5) Γ(2/5) Γ(1/2) / Γ(9/10): the
/// elastic Hertz contact lasts C δ_max / v. (The textbook 2.868 is C ×
/// (15/16)^(2/5) rounded, 1e-4 short.)
pub const HERTZ_CONTACT_TIME_FACTOR: f64 = 2.943_275_184_324_705;

/// Hertz's elastic impact of effective mass m*, radius R*, modulus E*, at
/// closing speed v.
pub fn hertz_impact(m_eff: f64, r_eff: f64, e_eff: f64, v: f64) -> Impact {
    let peak_overlap_m = (15.0 * m_eff * v * v / (16.0 * e_eff * r_eff.sqrt())).powf(0.4);
    Impact {
        contact_time_s: HERTZ_CONTACT_TIME_FACTOR * peak_overlap_m / v,
        peak_overlap_m,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_contact_time_factor_is_the_integral_it_is_defined_by() {
        // x = 1 − u² takes the 1/√ singularity at x = 1 away:
        // C = 2 ∫₀¹ 2u / √(1 − (1 − u²)^(5/2)) du, smooth (2/√2.5 at u = 0).
        let f = |u: f64| {
            if u == 0.0 {
                4.0 / 2.5f64.sqrt()
            } else {
                4.0 * u / (1.0 - (1.0 - u * u).powf(2.5)).sqrt()
            }
        };
        let n = 20_000;
        let h = 1.0 / n as f64;
        let simpson: f64 = (0..=n)
            .map(|k| {
                let w = if k == 0 || k == n {
                    1.0
                } else if k % 2 == 1 {
                    4.0
                } else {
                    2.0
                };
                w * f(k as f64 * h)
            })
            .sum::<f64>()
            * h
            / 3.0;
        assert!(
            (simpson - HERTZ_CONTACT_TIME_FACTOR).abs() < 1e-9,
            "{simpson} against {HERTZ_CONTACT_TIME_FACTOR}"
        );
    }

    #[test]
    fn a_half_sine_overlap_lasts_its_half_period() {
        let history: Vec<(f64, f64)> = (0..=400)
            .map(|k| {
                let t = k as f64 * 1e-3;
                let d = if (0.1..=0.3).contains(&t) {
                    ((t - 0.1) / 0.2 * std::f64::consts::PI).sin()
                } else {
                    -0.1
                };
                (t, d)
            })
            .collect();
        let i = first_impact(&history).unwrap();
        assert!(
            (i.contact_time_s - 0.2).abs() < 1e-3,
            "{}",
            i.contact_time_s
        );
        assert!((i.peak_overlap_m - 1.0).abs() < 1e-4);
        assert!(first_impact(&history[..250]).is_none());
    }
}

//! Head-on impacts from trajectories: contact time and peak overlap from the
//! overlap's zero crossings, restitution from the separation speed, and the
//! Hertz theory for e = 1: t_c = 2.868 (m*²/(R* E*² v))^(1/5),
//! δ_max = (15 m* v²/(16 E* √R*))^(2/5).

use crate::engine::driver::TrajectoryPoint;
use crate::spheres::Sphere;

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

/// Hertz's elastic impact of effective mass m*, radius R*, modulus E*, at
/// closing speed v.
pub fn hertz_impact(m_eff: f64, r_eff: f64, e_eff: f64, v: f64) -> Impact {
    Impact {
        contact_time_s: 2.868 * (m_eff * m_eff / (r_eff * e_eff * e_eff * v)).powf(0.2),
        peak_overlap_m: (15.0 * m_eff * v * v / (16.0 * e_eff * r_eff.sqrt())).powf(0.4),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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

//! Numerical safety: a run whose state is not finite, whose spheres move
//! faster than physics allows, or whose spheres overlap by more than half a
//! radius has left DEM's range of validity; it is stopped at the sample that
//! shows it, naming the sphere, the time and the likely cause.
//!
//! Every engine is checked the same way, from its sample and its fastest
//! sphere first: a sample whose sums are finite and whose largest δ/R* is at
//! most 0.5 (R* ≤ the smaller radius, so δ/R* bounds δ/r from above), with no
//! sphere above the speed bound, cannot hide a violation. Only a sample that
//! fails this test costs a read-back of the spheres (and a contact search on
//! the host) to find the culprit. The GPU finds its fastest sphere in the
//! sample's own reduce: an earlier test on the kinetic energy instead (below
//! what one lightest sphere at the bound would carry) failed on every sample
//! of any pour of more than a few hundred spheres, so each sample read every
//! sphere back.

use super::Engine;
use crate::error::Result;
use crate::metrics::contacts::Contacts;
use crate::physics::timestep::MAX_RAYLEIGH_FRACTION;
use crate::physics::walls::WallGeometry;
use crate::record::{Sample, Violation};
use crate::scenario::Scenario;

/// The bounds a run is held to.
#[derive(Debug, Clone, Copy)]
pub struct Limits {
    pub max_speed_m_s: f64,
    pub max_overlap_per_radius: f64,
}

impl Limits {
    pub fn of(scenario: &Scenario) -> Limits {
        Limits {
            max_speed_m_s: scenario.run.max_speed_m_s,
            max_overlap_per_radius: scenario.run.max_overlap_per_radius,
        }
    }

    /// Whether a sample, and the speed of the fastest sphere at its time,
    /// could hide a violation (see the module comment).
    fn suspicious(&self, s: &Sample, fastest_m_s: f64) -> bool {
        let sums = [
            s.ke_trans_j,
            s.ke_rot_j,
            s.pe_grav_j,
            s.e_elastic_j,
            s.overlap_max_rel,
        ];
        // The GPU's speed and overlap are f32 arithmetic, the read-back
        // check's f64 of the same f32 state: a margin far above f32
        // round-off keeps a value at a bound from slipping between the two.
        let near = |bound: f64| bound * (1.0 - 1e-5);
        sums.iter().any(|v| !v.is_finite())
            || !fastest_m_s.is_finite()
            || fastest_m_s > near(self.max_speed_m_s)
            || s.overlap_max_rel > near(self.max_overlap_per_radius)
    }
}

/// Checks the engine's state at `step` given its `sample` there;
/// `walls_enabled` are the walls switched on.
pub fn inspect(
    scenario: &Scenario,
    limits: &Limits,
    engine: &mut dyn Engine,
    step: u64,
    sample: &Sample,
    walls_enabled: &[bool],
) -> Result<Option<Violation>> {
    if !limits.suspicious(sample, engine.fastest_speed_m_s()?) {
        return Ok(None);
    }
    let t_s = sample.t_s;
    let violation = |sphere, what: String, cause: String| {
        Ok(Some(Violation {
            t_s,
            sphere,
            what,
            likely_cause: cause,
        }))
    };
    let spheres = engine.spheres()?;
    for (id, s) in &spheres {
        let values = [s.position_m, s.velocity_m_s, s.angular_velocity_rad_s];
        if values.iter().any(|v| v.iter().any(|x| !x.is_finite())) {
            return violation(
                Some(*id),
                format!(
                    "the state is not finite (position {:?} m, velocity {:?} m/s)",
                    s.position_m.as_slice(),
                    s.velocity_m_s.as_slice()
                ),
                time_step_cause(scenario, t_s),
            );
        }
        let speed = s.velocity_m_s.norm();
        if speed > limits.max_speed_m_s {
            return violation(
                Some(*id),
                format!(
                    "speed {speed:.4e} m/s is above the bound {:.4e} m/s (run.max_speed_m_s)",
                    limits.max_speed_m_s
                ),
                time_step_cause(scenario, t_s),
            );
        }
    }
    let bodies: Vec<_> = spheres.iter().map(|(_, s)| *s).collect();
    let walls: Vec<WallGeometry> = scenario
        .walls
        .iter()
        .zip(walls_enabled)
        .filter(|(_, &on)| on)
        .map(|(w, _)| w.geometry)
        .collect();
    let contacts = Contacts::find(&bodies, &walls);
    let overlap_cause = || {
        if step == 0 {
            "the spheres overlap at the start by more than run.max_overlap_per_radius: fix the sphere file (separate them), or keep particles.max_initial_overlap, which let them through, below run.max_overlap_per_radius".to_string()
        } else {
            time_step_cause(scenario, t_s)
        }
    };
    for c in &contacts.pairs {
        let smaller = bodies[c.i].radius_m.min(bodies[c.j].radius_m);
        if c.overlap_m > limits.max_overlap_per_radius * smaller {
            return violation(
                Some(spheres[c.i].0),
                format!(
                    "overlaps sphere {} by {:.4e} m, {:.3} of the smaller radius (limit {}, run.max_overlap_per_radius)",
                    spheres[c.j].0,
                    c.overlap_m,
                    c.overlap_m / smaller,
                    limits.max_overlap_per_radius
                ),
                overlap_cause(),
            );
        }
    }
    for c in &contacts.walls {
        let r = bodies[c.i].radius_m;
        if c.overlap_m > limits.max_overlap_per_radius * r {
            return violation(
                Some(spheres[c.i].0),
                format!(
                    "overlaps a wall by {:.4e} m, {:.3} of its radius (limit {}, run.max_overlap_per_radius)",
                    c.overlap_m,
                    c.overlap_m / r,
                    limits.max_overlap_per_radius
                ),
                overlap_cause(),
            );
        }
    }
    if !sample.total_energy_j().is_finite() {
        return violation(
            None,
            "the energy sums are not finite".to_string(),
            time_step_cause(scenario, t_s),
        );
    }
    Ok(None)
}

/// Why a run with this time step is likely to have blown up.
fn time_step_cause(scenario: &Scenario, t_s: f64) -> String {
    let dt = scenario.run.dt_s;
    let rayleigh = scenario.rayleigh_time_s;
    let fraction = dt / rayleigh;
    if fraction > MAX_RAYLEIGH_FRACTION {
        format!(
            "time step too large for the stiffness: dt = {dt:e} s is {fraction:.3} of the Rayleigh time {rayleigh:e} s \
             (E = {:e} Pa, limit {MAX_RAYLEIGH_FRACTION}); lower run.dt_s, or use dt_s = \"auto\"",
            scenario
                .particle_materials
                .iter()
                .map(|m| m.youngs_modulus_pa)
                .fold(0.0, f64::max)
        )
    } else if let Some(cause) = gravity_or_speed_cause(scenario, t_s) {
        cause
    } else {
        format!(
            "dt = {dt:e} s is within the stability limit ({fraction:.3} of the Rayleigh time), so more likely \
             spheres that start concentric or deeply overlapping, or a material or perturbation out of range: \
             check the initial spheres and the materials"
        )
    }
}

/// Gravity or an initial velocity that alone brings spheres near the speed
/// bound by the time `t_s` of the stop, when it is that.
fn gravity_or_speed_cause(scenario: &Scenario, t_s: f64) -> Option<String> {
    let g = scenario.gravity_m_s2.norm();
    let bound = scenario.run.max_speed_m_s;
    let fall_time_s = bound / g;
    if g > 0.0 && g * t_s >= 0.5 * bound {
        return Some(format!(
            "gravity of {g:e} m/s² takes a free sphere past the speed bound {bound:.4e} m/s in {fall_time_s:.3e} s, \
             within the run: check gravity_m_s2 (Earth's is 9.81 m/s²), or raise run.max_speed_m_s"
        ));
    }
    // The largest sphere of each material at rest on a floor of its own
    // material: its Hertz overlap under its weight, δ = (3 m g / (4 E* √r))^(2/3)
    // with E* = E / (2 (1 − ν²)), as a fraction of its radius; the deepest.
    let resting_overlap = (0..scenario.particle_materials.len())
        .map(|k| {
            let m = &scenario.particle_materials[k];
            let r = (0..scenario.spheres.len())
                .filter(|&id| scenario.sphere_materials[id] as usize == k)
                .map(|id| scenario.spheres[id].radius_m)
                .fold(0.0, f64::max);
            let weight_n = crate::scenario::sphere_mass_kg(r, m.density_kg_m3) * g;
            let e_star = m.youngs_modulus_pa / (2.0 * (1.0 - m.poisson_ratio * m.poisson_ratio));
            (3.0 * weight_n / (4.0 * e_star * r.sqrt())).powf(2.0 / 3.0) / r
        })
        .fold(0.0, f64::max);
    let limit = scenario.run.max_overlap_per_radius;
    if resting_overlap > 0.5 * limit {
        return Some(format!(
            "gravity of {g:e} m/s² alone presses a resting sphere {resting_overlap:.3} of its radius into a wall \
             (Hertz, under its weight), against the bound {limit} (run.max_overlap_per_radius): check gravity_m_s2 \
             (Earth's is 9.81 m/s²)"
        ));
    }
    let fastest = scenario
        .spheres
        .iter()
        .map(|s| s.velocity_m_s.norm())
        .fold(0.0, f64::max);
    (fastest > 0.5 * bound).then(|| {
        format!(
            "an initial speed of {fastest:.4e} m/s, near the speed bound {bound:.4e} m/s (half the smallest radius \
             per step): lower the initial velocities, or lower run.dt_s"
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A pour of many spheres at ordinary speeds carries far more kinetic
    /// energy than one sphere at the bound: only the fastest sphere's speed
    /// may make it suspicious, and anything non-finite always does.
    #[test]
    fn only_a_fast_sphere_a_deep_overlap_or_a_non_finite_sum_is_suspicious() {
        let limits = Limits {
            max_speed_m_s: 40.0,
            max_overlap_per_radius: 0.5,
        };
        let pour = Sample {
            ke_trans_j: 1e6,
            overlap_max_rel: 0.01,
            ..Sample::default()
        };
        assert!(!limits.suspicious(&pour, 2.0));
        assert!(limits.suspicious(&pour, 40.5));
        assert!(limits.suspicious(&pour, f64::NAN));
        let deep = Sample {
            overlap_max_rel: 0.6,
            ..pour
        };
        assert!(limits.suspicious(&deep, 2.0));
        let broken = Sample {
            e_elastic_j: f64::INFINITY,
            ..pour
        };
        assert!(limits.suspicious(&broken, 2.0));
    }
}

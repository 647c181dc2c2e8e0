//! Numerical safety: a run whose state is not finite, whose spheres move
//! faster than physics allows, or whose spheres overlap by more than half a
//! radius has left DEM's range of validity; it is stopped at the sample that
//! shows it, naming the sphere, the time and the likely cause.
//!
//! Every engine is checked the same way, from its sample first: a sample
//! whose sums are finite, whose translational kinetic energy is below what
//! one lightest sphere at the speed bound would carry, and whose largest
//! δ/R* is at most 0.5 (R* ≤ the smaller radius, so δ/R* bounds δ/r from
//! above) cannot hide a violation. Only a sample that fails this test costs a
//! read-back of the spheres to find the culprit.

use super::{Engine, Sample};
use crate::error::Result;
use crate::metrics::contacts::Contacts;
use crate::physics::timestep::MAX_RAYLEIGH_FRACTION;
use crate::physics::walls::WallGeometry;
use crate::scenario::{sphere_mass_kg, Scenario};

/// Default of `run.max_overlap_per_radius`: overlaps beyond this fraction
/// of the smaller radius stop a run.
pub const MAX_OVERLAP_PER_RADIUS: f64 = 0.5;

/// What stopped a run.
#[derive(Debug, Clone, PartialEq)]
pub struct Violation {
    pub t_s: f64,
    /// The scenario id of the sphere, when one can be named.
    pub sphere: Option<usize>,
    pub what: String,
    pub likely_cause: String,
}

impl std::fmt::Display for Violation {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        match self.sphere {
            Some(id) => write!(f, "sphere {id} at t = {:.6e} s: {}", self.t_s, self.what)?,
            None => write!(f, "at t = {:.6e} s: {}", self.t_s, self.what)?,
        }
        write!(f, "; likely cause: {}", self.likely_cause)
    }
}

/// The bounds a run is held to.
#[derive(Debug, Clone, Copy)]
pub struct Limits {
    pub max_speed_m_s: f64,
    pub max_overlap_per_radius: f64,
    lightest_kg: f64,
}

impl Limits {
    pub fn of(scenario: &Scenario) -> Limits {
        let r_min = scenario
            .spheres
            .iter()
            .map(|s| s.radius_m)
            .fold(f64::INFINITY, f64::min);
        Limits {
            max_speed_m_s: scenario.run.max_speed_m_s,
            max_overlap_per_radius: scenario.run.max_overlap_per_radius,
            lightest_kg: sphere_mass_kg(r_min, scenario.particle_material.density_kg_m3),
        }
    }

    /// Whether a sample could hide a violation (see the module comment).
    fn suspicious(&self, s: &Sample) -> bool {
        let sums = [
            s.ke_trans_j,
            s.ke_rot_j,
            s.pe_grav_j,
            s.e_elastic_j,
            s.overlap_max_rel,
        ];
        sums.iter().any(|v| !v.is_finite())
            || s.ke_trans_j > 0.5 * self.lightest_kg * self.max_speed_m_s.powi(2)
            || s.overlap_max_rel > self.max_overlap_per_radius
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
    if !limits.suspicious(sample) {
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
                time_step_cause(scenario),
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
                time_step_cause(scenario),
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
            "the spheres overlap at the start: fix the sphere file (particles.max_initial_overlap let it through)".to_string()
        } else {
            time_step_cause(scenario)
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
            time_step_cause(scenario),
        );
    }
    Ok(None)
}

/// Why a run with this time step is likely to have blown up.
fn time_step_cause(scenario: &Scenario) -> String {
    let dt = scenario.run.dt_s;
    let rayleigh = scenario.rayleigh_time_s;
    let fraction = dt / rayleigh;
    if fraction > MAX_RAYLEIGH_FRACTION {
        format!(
            "time step too large for the stiffness: dt = {dt:e} s is {fraction:.3} of the Rayleigh time {rayleigh:e} s \
             (E = {:e} Pa, limit {MAX_RAYLEIGH_FRACTION}); lower run.dt_s, or use dt_s = \"auto\"",
            scenario.particle_material.youngs_modulus_pa
        )
    } else {
        format!(
            "dt = {dt:e} s is within the stability limit ({fraction:.3} of the Rayleigh time), so more likely \
             spheres that start concentric or deeply overlapping, or inside a wall, or an extreme initial \
             velocity: check the sphere file"
        )
    }
}

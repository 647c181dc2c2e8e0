//! Contact kinematics (what LIGGGHTS' `surface_model_default.h` computes) and
//! the dispatch to a contact law. Sign conventions: `normal` points from the
//! other body to sphere i; `normal_speed_m_s` is negative while approaching.

use super::Vec3;

/// Default of `run.max_overlap_per_radius`: overlaps beyond this fraction
/// of the smaller radius stop a run.
pub const MAX_OVERLAP_PER_RADIUS: f64 = 0.5;

/// The state of one sphere as a contact sees it.
#[derive(Debug, Clone, Copy)]
pub struct Body {
    pub position_m: Vec3,
    pub velocity_m_s: Vec3,
    pub angular_velocity_rad_s: Vec3,
    pub radius_m: f64,
    pub mass_kg: f64,
}

/// Relative motion at a contact, seen from sphere i.
#[derive(Debug, Clone, Copy)]
pub struct ContactKinematics {
    pub normal: Vec3,
    pub overlap_m: f64,
    pub normal_speed_m_s: f64,
    /// Relative tangential velocity of the contact points, rolling included.
    pub tangential_velocity_m_s: Vec3,
    /// Lever arm of sphere i: r_i − δ/2 (LIGGGHTS' `cri`).
    pub lever_arm_m: f64,
    pub effective_radius_m: f64,
    pub effective_mass_kg: f64,
}

impl ContactKinematics {
    /// δ/R*, the overlap ratio the metrics report.
    pub fn overlap_ratio(&self) -> f64 {
        self.overlap_m / self.effective_radius_m
    }
}

/// Contact of sphere i with sphere j, if they overlap.
#[inline]
pub fn sphere_sphere(i: &Body, j: &Body) -> Option<ContactKinematics> {
    let delta = i.position_m - j.position_m;
    let radius_sum = i.radius_m + j.radius_m;
    let distance_sq = delta.norm_squared();
    if distance_sq >= radius_sum * radius_sum {
        return None;
    }
    let distance = distance_sq.sqrt();
    let normal = delta / distance;
    let overlap_m = radius_sum - distance;
    let lever_i = i.radius_m - 0.5 * overlap_m;
    let lever_j = j.radius_m - 0.5 * overlap_m;
    let rolling = lever_i * i.angular_velocity_rad_s + lever_j * j.angular_velocity_rad_s;
    Some(kinematics(
        normal,
        overlap_m,
        i.velocity_m_s - j.velocity_m_s,
        rolling,
        lever_i,
        i.radius_m * j.radius_m / radius_sum,
        i.mass_kg * j.mass_kg / (i.mass_kg + j.mass_kg),
    ))
}

/// Contact of sphere i with a resting wall whose surface is `distance_m` from
/// the centre along `normal` (pointing from the wall to the centre). A wall
/// is a sphere of infinite radius and mass: R* = r, m* = m.
pub fn sphere_wall(i: &Body, normal: Vec3, distance_m: f64) -> ContactKinematics {
    let overlap_m = i.radius_m - distance_m;
    let lever_i = i.radius_m - 0.5 * overlap_m;
    kinematics(
        normal,
        overlap_m,
        i.velocity_m_s,
        lever_i * i.angular_velocity_rad_s,
        lever_i,
        i.radius_m,
        i.mass_kg,
    )
}

fn kinematics(
    normal: Vec3,
    overlap_m: f64,
    relative_velocity: Vec3,
    rolling: Vec3,
    lever_arm_m: f64,
    effective_radius_m: f64,
    effective_mass_kg: f64,
) -> ContactKinematics {
    let normal_speed_m_s = relative_velocity.dot(&normal);
    let tangential = relative_velocity - normal_speed_m_s * normal;
    ContactKinematics {
        normal,
        overlap_m,
        normal_speed_m_s,
        tangential_velocity_m_s: tangential + normal.cross(&rolling),
        lever_arm_m,
        effective_radius_m,
        effective_mass_kg,
    }
}

/// Stiffness and damping of a contact at its current overlap.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Coefficients {
    pub kn: f64,
    pub kt: f64,
    pub gamma_n: f64,
    pub gamma_t: f64,
    /// Elastic energy stored by the normal spring, J.
    pub normal_energy_j: f64,
}

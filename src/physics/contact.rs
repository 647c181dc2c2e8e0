//! Contact kinematics (what LIGGGHTS' `surface_model_default.h` computes) and
//! the dispatch to a contact law. Sign conventions: `normal` points from the
//! other body to sphere i; `normal_speed_m_s` is negative while approaching.

use super::material::PairMaterial;
use super::tangential_history;
use super::{hertz_mindlin, hooke, Vec3};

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

/// The soft-sphere laws, both with LIGGGHTS' `tangential history`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ContactLaw {
    HertzMindlin,
    Hooke { characteristic_velocity_m_s: f64 },
}

/// What a contact does to sphere i.
#[derive(Debug, Clone, Copy)]
pub struct ContactResponse {
    pub force_n: Vec3,
    pub torque_n_m: Vec3,
    /// Tangential spring displacement to keep for the next step.
    pub shear_m: Vec3,
    /// Normal plus tangential spring energy of this contact, J.
    pub elastic_energy_j: f64,
}

impl ContactLaw {
    pub fn coefficients(&self, pair: &PairMaterial, c: &ContactKinematics) -> Coefficients {
        match *self {
            ContactLaw::HertzMindlin => hertz_mindlin::coefficients(pair, c),
            ContactLaw::Hooke {
                characteristic_velocity_m_s,
            } => hooke::coefficients(pair, c, characteristic_velocity_m_s),
        }
    }

    /// Force and torque on sphere i. `shear_m` is the tangential displacement
    /// of the previous step (zero for a new contact); it is advanced by dt
    /// only when `update_history` (not in the setup force evaluation).
    // The force pass's innermost call, like the small functions it calls
    // (marked #[inline]): inlined, their struct results stay in registers
    // (the CPU's dense phase ran about 5 % faster, measured).
    #[inline(always)]
    pub fn respond(
        &self,
        pair: &PairMaterial,
        c: &ContactKinematics,
        shear_m: Vec3,
        dt_s: f64,
        update_history: bool,
    ) -> ContactResponse {
        let k = self.coefficients(pair, c);
        let normal_force = k.kn * c.overlap_m - k.gamma_n * c.normal_speed_m_s;
        let tangential = tangential_history::respond(
            &k,
            pair.friction,
            normal_force,
            c,
            shear_m,
            dt_s,
            update_history,
        );
        ContactResponse {
            force_n: normal_force * c.normal + tangential.force_n,
            torque_n_m: -c.lever_arm_m * c.normal.cross(&tangential.force_n),
            shear_m: tangential.shear_m,
            elastic_energy_j: k.normal_energy_j + tangential.elastic_energy_j,
        }
    }
}

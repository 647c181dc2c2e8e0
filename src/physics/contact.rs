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
    // One division, not three.
    let normal = delta * (1.0 / distance);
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

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn assert_close(a: Vec3, b: Vec3) {
        assert!((a - b).norm() < 1e-12, "{a:?} vs {b:?}");
    }

    fn body(position_m: Vec3, velocity_m_s: Vec3, spin: Vec3, radius_m: f64, mass_kg: f64) -> Body {
        Body {
            position_m,
            velocity_m_s,
            angular_velocity_rad_s: spin,
            radius_m,
            mass_kg,
        }
    }

    #[test]
    fn spheres_apart_or_just_touching_have_no_contact() {
        let j = body(Vec3::zeros(), Vec3::zeros(), Vec3::zeros(), 2e-3, 3.0);
        for gap in [3e-3, 3.001e-3, 1.0] {
            let i = body(
                Vec3::new(0.0, 0.0, gap),
                Vec3::zeros(),
                Vec3::zeros(),
                1e-3,
                1.0,
            );
            assert!(sphere_sphere(&i, &j).is_none(), "centres {gap} m apart");
        }
    }

    /// Sphere i (r = 1 mm, 1 kg) 2.9 mm above sphere j (r = 2 mm, 3 kg):
    /// overlap 0.1 mm. The contact points' velocities, worked out from
    /// each body's motion: i's lowest point moves at v_i + ω_i × (−ℓ_i n),
    /// j's highest at v_j + ω_j × (ℓ_j n), with ℓ = r − δ/2.
    #[test]
    fn two_sphere_kinematics_by_hand() {
        let i = body(
            Vec3::new(0.0, 0.0, 2.9e-3),
            Vec3::new(1.0, 0.0, -2.0),
            Vec3::new(0.0, 10.0, 0.0),
            1e-3,
            1.0,
        );
        let j = body(
            Vec3::zeros(),
            Vec3::new(0.5, 0.0, 1.0),
            Vec3::new(0.0, 20.0, 0.0),
            2e-3,
            3.0,
        );
        let c = sphere_sphere(&i, &j).expect("overlapping");
        assert_relative_eq!(c.overlap_m, 1e-4, max_relative = 1e-9);
        assert_close(c.normal, Vec3::z());
        assert_relative_eq!(c.normal_speed_m_s, -3.0, epsilon = 1e-12);
        assert_relative_eq!(c.lever_arm_m, 0.95e-3, max_relative = 1e-9);
        assert_relative_eq!(c.effective_radius_m, 2e-3 / 3.0, max_relative = 1e-12);
        assert_relative_eq!(c.effective_mass_kg, 0.75, max_relative = 1e-12);
        assert_relative_eq!(c.overlap_ratio(), 1e-4 / (2e-3 / 3.0), max_relative = 1e-9);
        // i's point: 1 − 10 · 0.95e-3 along x; j's: 0.5 + 20 · 1.95e-3.
        let slip = (1.0 - 10.0 * 0.95e-3) - (0.5 + 20.0 * 1.95e-3);
        assert_close(c.tangential_velocity_m_s, Vec3::new(slip, 0.0, 0.0));
    }

    /// A wall is a body of infinite radius and mass at rest: R* = r,
    /// m* = m, and only the sphere's motion slips at the contact.
    #[test]
    fn wall_kinematics_by_hand() {
        let i = body(
            Vec3::new(0.0, 0.0, 0.9e-3),
            Vec3::new(1.0, 0.5, -2.0),
            Vec3::new(0.0, 10.0, 0.0),
            1e-3,
            2.0,
        );
        let c = sphere_wall(&i, Vec3::z(), 0.9e-3);
        assert_relative_eq!(c.overlap_m, 1e-4, max_relative = 1e-9);
        assert_relative_eq!(c.normal_speed_m_s, -2.0, epsilon = 1e-12);
        assert_relative_eq!(c.lever_arm_m, 0.95e-3, max_relative = 1e-9);
        assert_eq!(c.effective_radius_m, 1e-3);
        assert_eq!(c.effective_mass_kg, 2.0);
        assert_close(
            c.tangential_velocity_m_s,
            Vec3::new(1.0 - 10.0 * 0.95e-3, 0.5, 0.0),
        );
    }
}

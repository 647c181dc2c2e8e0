//! The contact law: a named law's stiffness and damping (Hertz–Mindlin or
//! Hooke), the damped normal force, and the tangential history, combined
//! into what a contact does to a sphere. The laws read the kinematics of
//! `contact`; this module is the one that knows them all.

use super::contact::{Coefficients, ContactKinematics};
use super::material::PairMaterial;
use super::tangential_history::TangentialLaw;
use super::{hertz_mindlin, hooke, Vec3};

/// The soft-sphere laws, each with a tangential history law
/// (tangential_history.rs).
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
    /// The tangential part of `force_n` (the other body's torque is its
    /// lever arm times −n × this).
    pub tangential_force_n: Vec3,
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
    /// only when `update_history` (not in the setup force evaluation);
    /// `tangential` bounds it by friction.
    // The force pass's innermost call, like the small functions it calls
    // (marked #[inline]): inlined, their struct results stay in registers
    // instead of going through memory.
    #[inline(always)]
    pub fn respond(
        &self,
        pair: &PairMaterial,
        c: &ContactKinematics,
        shear_m: Vec3,
        dt_s: f64,
        update_history: bool,
        tangential: TangentialLaw,
    ) -> ContactResponse {
        let k = self.coefficients(pair, c);
        let normal_force = k.kn * c.overlap_m - k.gamma_n * c.normal_speed_m_s;
        let tangential = tangential.respond(
            &k,
            pair.friction,
            normal_force,
            c,
            shear_m,
            (dt_s, update_history),
        );
        ContactResponse {
            force_n: normal_force * c.normal + tangential.force_n,
            torque_n_m: -c.lever_arm_m * c.normal.cross(&tangential.force_n),
            tangential_force_n: tangential.force_n,
            shear_m: tangential.shear_m,
            elastic_energy_j: k.normal_energy_j + tangential.elastic_energy_j,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::material::Material;

    /// The elastic energy of a contact is its normal spring's, 2/5 kn δ²
    /// (Hertz), plus its tangential spring's, ½ kt |ξ|² (found missing by
    /// cargo-mutants: the energy test's spheres are frictionless, so a
    /// tangential energy subtracted instead of added passed every test).
    #[test]
    fn a_contact_stores_its_normal_and_its_tangential_spring_energy() {
        let m = Material {
            name: "m".into(),
            density_kg_m3: 2500.0,
            youngs_modulus_pa: 5e6,
            poisson_ratio: 0.3,
            restitution: 0.5,
            friction: 0.5,
        };
        let pair = PairMaterial::between(&m, &m, crate::physics::material::PairRules::of(&m));
        let c = ContactKinematics {
            normal: Vec3::z(),
            overlap_m: 1e-5,
            normal_speed_m_s: 0.0,
            tangential_velocity_m_s: Vec3::zeros(),
            lever_arm_m: 1e-3,
            effective_radius_m: 1e-3,
            effective_mass_kg: 1e-5,
        };
        // kt ξ = 8e-4 N, under the cap μ kn δ = 1.8e-3 N: it sticks.
        let spring = Vec3::new(1e-6, 0.0, 0.0);
        let r = ContactLaw::HertzMindlin.respond(
            &pair,
            &c,
            spring,
            1e-6,
            false,
            TangentialLaw::Liggghts,
        );
        let k = ContactLaw::HertzMindlin.coefficients(&pair, &c);
        let normal = 0.4 * k.kn * c.overlap_m * c.overlap_m;
        let tangential = 0.5 * k.kt * spring.norm_squared();
        assert!(
            tangential > 1e-3 * normal,
            "the test needs both springs to count"
        );
        approx::assert_relative_eq!(
            r.elastic_energy_j,
            normal + tangential,
            max_relative = 1e-12
        );
    }
}

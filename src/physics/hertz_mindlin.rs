//! Hertz normal contact with a Mindlin tangential spring, exactly as LIGGGHTS
//! `pair_style gran model hertz tangential history` (`normal_model_hertz.h`):
//! Sn = 2E*√(R*δ), St = 8G*√(R*δ), kn = 4/3 E*√(R*δ), kt = St,
//! γn = −2√(5/6) β √(Sn m*), γt = −2√(5/6) β √(St m*). Since St/Sn =
//! 4G*/E* at every overlap, γt = γn √(4G*/E*), a constant of the pair
//! (`PairMaterial::tangential_per_normal_damping`): one square root fewer
//! a contact.

use super::contact::{Coefficients, ContactKinematics};
use super::material::PairMaterial;

/// √(5/6), the factor of LIGGGHTS' damping.
const SQRT_FIVE_SIXTHS: f64 = 0.912_870_929_175_276_9;

#[inline]
pub fn coefficients(pair: &PairMaterial, c: &ContactKinematics) -> Coefficients {
    // A pair found touching by its squared distance can still get a
    // slightly negative overlap from a square root that is not exactly
    // rounded (Vulkan allows a few ulp; NVIDIA's fast path and Metal's fast
    // math use them): no overlap, not the NaN of √(negative).
    let sqrt_rd = (c.effective_radius_m * c.overlap_m.max(0.0)).sqrt();
    let sn = 2.0 * pair.effective_youngs_pa * sqrt_rd;
    let st = 8.0 * pair.effective_shear_pa * sqrt_rd;
    let kn = 4.0 / 3.0 * pair.effective_youngs_pa * sqrt_rd;
    let gamma_n = -2.0 * SQRT_FIVE_SIXTHS * pair.damping_beta * (sn * c.effective_mass_kg).sqrt();
    Coefficients {
        kn,
        kt: st,
        gamma_n,
        gamma_t: gamma_n * pair.tangential_per_normal_damping,
        // ∫ 4/3 E* √R* δ^(3/2) dδ = 8/15 E* √R* δ^(5/2) = 2/5 kn δ².
        normal_energy_j: 0.4 * kn * c.overlap_m * c.overlap_m,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::Vec3;

    /// A contact at rest (no relative motion) of R* = 1 mm.
    fn at_rest(overlap_m: f64, effective_mass_kg: f64) -> ContactKinematics {
        ContactKinematics {
            normal: Vec3::z(),
            overlap_m,
            normal_speed_m_s: 0.0,
            tangential_velocity_m_s: Vec3::zeros(),
            lever_arm_m: 1e-3,
            effective_radius_m: 1e-3,
            effective_mass_kg,
        }
    }

    /// Two spheres of a soft glass-like material (e = 0.5, μ = 0.5).
    fn soft_glass_pair() -> PairMaterial {
        let m = crate::physics::material::Material {
            name: "m".into(),
            density_kg_m3: 2500.0,
            youngs_modulus_pa: 5e6,
            poisson_ratio: 0.3,
            restitution: 0.5,
            friction: 0.5,
        };
        PairMaterial::between(&m, &m, crate::physics::material::PairRules::of(&m))
    }

    #[test]
    fn a_contact_that_only_just_touches_has_finite_coefficients() {
        let pair = soft_glass_pair();
        for overlap_m in [0.0, -f64::MIN_POSITIVE, -1e-12, -4.0 * f64::EPSILON * 0.004] {
            let c = ContactKinematics {
                normal: Vec3::x(),
                overlap_m,
                normal_speed_m_s: -1.0,
                tangential_velocity_m_s: Vec3::zeros(),
                lever_arm_m: 2e-3,
                effective_radius_m: 1e-3,
                effective_mass_kg: 1e-5,
            };
            let k = coefficients(&pair, &c);
            for v in [k.kn, k.kt, k.gamma_n, k.gamma_t, k.normal_energy_j] {
                // NaN, which √(negative) gives, fails this.
                assert!(v == 0.0, "overlap {overlap_m}: {k:?}");
            }
        }
    }

    #[test]
    fn normal_force_is_hertz() {
        let elastic = crate::physics::material::PairRules {
            restitution: 1.0,
            friction: 0.0,
        };
        let pair = PairMaterial::of_effective(3.0e6, 1.0e6, elastic);
        let c = at_rest(1e-5, 1e-4);
        let k = coefficients(&pair, &c);
        // F = 4/3 E* √R* δ^1.5 = 4/3 · 3e6 · 10^−1.5 · 10^−7.5 = 4e-3 N.
        approx::assert_relative_eq!(k.kn * c.overlap_m, 4.0e-3, max_relative = 1e-12);
        assert_eq!(k.gamma_n, 0.0);
    }

    /// The tangential dashpot dissipates, with LIGGGHTS' damping ratio:
    /// γt / (2 √(kt m*)) = √(5/6) |β|, β = ln e / √(ln² e + π²), the
    /// normal dashpot's relation with St for Sn (`normal_model_hertz.h`).
    /// (cargo-mutants: a γt of the wrong sign or size passed every test.)
    #[test]
    fn the_tangential_dashpot_has_liggghts_damping_ratio() {
        let pair = soft_glass_pair();
        let c = at_rest(1e-5, 1e-5);
        let k = coefficients(&pair, &c);
        let ln_e = 0.5f64.ln();
        let beta = ln_e.abs() / (ln_e * ln_e + std::f64::consts::PI.powi(2)).sqrt();
        let ratio = k.gamma_t / (2.0 * (k.kt * c.effective_mass_kg).sqrt());
        assert!(
            (ratio - (5.0f64 / 6.0).sqrt() * beta).abs() < 1e-12,
            "damping ratio {ratio}, β {beta}"
        );
    }
}

//! Linear spring-dashpot, as LIGGGHTS `model hooke` (`normal_model_hooke.h`):
//! kn = 16/15 √R* E* (15 m* v_c² / (16 √R* E*))^(1/5), kt = kn,
//! γn = √(4 m* kn ln²e / (ln²e + π²)), γt = γn. Since β² = ln²e/(ln²e + π²)
//! (β < 0), that damping is −2β√(m* kn), the form used here and on the GPU.

use super::contact::{Coefficients, ContactKinematics};
use super::material::PairMaterial;

pub fn coefficients(
    pair: &PairMaterial,
    c: &ContactKinematics,
    characteristic_velocity_m_s: f64,
) -> Coefficients {
    let sqrt_r = c.effective_radius_m.sqrt();
    let e_star = pair.effective_youngs_pa;
    let v = characteristic_velocity_m_s;
    let kn = 16.0 / 15.0
        * sqrt_r
        * e_star
        * (15.0 * c.effective_mass_kg * v * v / (16.0 * sqrt_r * e_star)).powf(0.2);
    let gamma_n = -2.0 * pair.damping_beta * (c.effective_mass_kg * kn).sqrt();
    Coefficients {
        kn,
        kt: kn,
        gamma_n,
        gamma_t: gamma_n,
        normal_energy_j: 0.5 * kn * c.overlap_m * c.overlap_m,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::material::PairRules;
    use crate::physics::Vec3;

    /// LIGGGHTS' Hooke stiffness is the one whose elastic impact at the
    /// characteristic velocity v_c stores Hertz's peak energy: ½ kn δ_H² =
    /// ½ m* v_c², δ_H Hertz's peak overlap at v_c. Its damping restitutes e:
    /// a linear oscillator with ζ = γ / (2 √(m k)) rebounds at
    /// exp(−π ζ / √(1 − ζ²)).
    #[test]
    fn hooke_stores_hertz_energy_at_v_c_and_restitutes_e() {
        let (m_star, r_star, e_star, v_c, e) = (1e-4, 1e-3, 1e7, 2.5, 0.5);
        let rules = PairRules {
            restitution: e,
            friction: 0.5,
        };
        let pair = PairMaterial::of_effective(e_star, 0.4 * e_star, rules);
        let contact = ContactKinematics {
            normal: Vec3::z(),
            overlap_m: 2e-5,
            normal_speed_m_s: -1.0,
            tangential_velocity_m_s: Vec3::zeros(),
            lever_arm_m: r_star,
            effective_radius_m: r_star,
            effective_mass_kg: m_star,
        };
        let c = coefficients(&pair, &contact, v_c);
        let hertz = crate::metrics::impact::hertz_impact(m_star, r_star, e_star, v_c);
        let stored = 0.5 * c.kn * hertz.peak_overlap_m.powi(2);
        assert!(
            (stored / (0.5 * m_star * v_c * v_c) - 1.0).abs() < 1e-12,
            "{c:?}"
        );
        let zeta = c.gamma_n / (2.0 * (m_star * c.kn).sqrt());
        let rebound = (-std::f64::consts::PI * zeta / (1.0 - zeta * zeta).sqrt()).exp();
        assert!((rebound - e).abs() < 1e-12, "e = {rebound}");
        assert_eq!((c.kt, c.gamma_t), (c.kn, c.gamma_n));
        assert!((c.normal_energy_j - 0.5 * c.kn * 4e-10).abs() < 1e-12 * c.normal_energy_j);
    }
}

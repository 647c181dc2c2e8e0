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

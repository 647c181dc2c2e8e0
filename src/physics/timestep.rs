//! The Rayleigh time-step rule: the time a Rayleigh surface wave needs to cross
//! the smallest sphere bounds the time step of explicit DEM.

/// A time step above this fraction of the Rayleigh time is refused unless
/// forced: below about six steps per Rayleigh period the contact force is
/// sampled too coarsely for energy and overlap to mean anything.
pub const MAX_RAYLEIGH_FRACTION: f64 = 0.5;

/// t_R = π r_min sqrt(ρ/G) / (0.1631 ν + 0.8766), with G = E / (2(1+ν)).
pub fn rayleigh_time_s(
    min_radius_m: f64,
    density_kg_m3: f64,
    youngs_modulus_pa: f64,
    poisson_ratio: f64,
) -> f64 {
    let shear_modulus_pa = youngs_modulus_pa / (2.0 * (1.0 + poisson_ratio));
    std::f64::consts::PI * min_radius_m * (density_kg_m3 / shear_modulus_pa).sqrt()
        / (0.1631 * poisson_ratio + 0.8766)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rayleigh_time_of_the_standard_material() {
        // Hand evaluation: G = 5e6/2.6, sqrt(2500/G) = 0.036056, π·1.6e-3·0.036056
        // = 1.81236e-4, divided by 0.92553.
        let t = rayleigh_time_s(1.6e-3, 2500.0, 5e6, 0.3);
        approx::assert_relative_eq!(t, 1.95818e-4, max_relative = 1e-4);
    }
}

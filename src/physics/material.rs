//! Materials and the effective properties of a contact between two of them,
//! with the combination rules of LIGGGHTS (`global_properties.cpp`).

/// Bulk properties of a material, SI units.
#[derive(Debug, Clone, PartialEq)]
pub struct Material {
    pub name: String,
    pub density_kg_m3: f64,
    pub youngs_modulus_pa: f64,
    pub poisson_ratio: f64,
    /// Normal restitution of contacts this material governs.
    pub restitution: f64,
    /// Coulomb friction coefficient of contacts this material governs.
    pub friction: f64,
}

/// Restitution and friction of one kind of contact: a material's own for
/// contacts between two spheres of it, a wall's for its contacts, or a
/// scenario's `[[material_pairs]]` entry for two particle materials.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairRules {
    pub restitution: f64,
    pub friction: f64,
}

impl PairRules {
    /// The rules a material sets for the contacts it governs.
    pub fn of(m: &Material) -> Self {
        PairRules {
            restitution: m.restitution,
            friction: m.friction,
        }
    }
}

/// Effective properties of one kind of contact (two particle materials, or
/// a particle material and a wall).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairMaterial {
    /// E* = 1/((1-ν1²)/E1 + (1-ν2²)/E2).
    pub effective_youngs_pa: f64,
    /// G* = 1/(2(2-ν1)(1+ν1)/E1 + 2(2-ν2)(1+ν2)/E2).
    pub effective_shear_pa: f64,
    pub friction: f64,
    /// The coefficient of restitution the damping is set from (kept for the
    /// exports, which give e itself to LIGGGHTS and YADE).
    pub restitution: f64,
    /// β = ln e / sqrt(ln²e + π²); 0 for e = 1, negative otherwise, −1 at
    /// e = 0.
    pub damping_beta: f64,
    /// √(4G*/E*): Hertz–Mindlin's γt/γn = √(St/Sn) at every overlap, kept
    /// so that a contact takes one square root fewer.
    pub tangential_per_normal_damping: f64,
}

impl PairMaterial {
    /// Contact of `a` with `b`, with the restitution and friction of
    /// `rules`; E* and G* combine the two as LIGGGHTS does (YADE's E* is
    /// the same; its shear stiffness of two unlike materials is not:
    /// docs/exports.md).
    pub fn between(a: &Material, b: &Material, rules: PairRules) -> Self {
        let (ea, na) = (a.youngs_modulus_pa, a.poisson_ratio);
        let (eb, nb) = (b.youngs_modulus_pa, b.poisson_ratio);
        let effective_youngs_pa = 1.0 / ((1.0 - na * na) / ea + (1.0 - nb * nb) / eb);
        let effective_shear_pa =
            1.0 / (2.0 * (2.0 - na) * (1.0 + na) / ea + 2.0 * (2.0 - nb) * (1.0 + nb) / eb);
        PairMaterial::of_effective(effective_youngs_pa, effective_shear_pa, rules)
    }

    /// Contact of effective moduli E* and G*, with the restitution and
    /// friction of `rules`.
    pub fn of_effective(
        effective_youngs_pa: f64,
        effective_shear_pa: f64,
        rules: PairRules,
    ) -> Self {
        PairMaterial {
            effective_youngs_pa,
            effective_shear_pa,
            friction: rules.friction,
            restitution: rules.restitution,
            damping_beta: damping_beta(rules.restitution),
            tangential_per_normal_damping: (4.0 * effective_shear_pa / effective_youngs_pa).sqrt(),
        }
    }
}

/// β = ln e / sqrt(ln²e + π²) (LIGGGHTS' damping from restitution); −1 at
/// e = 0, the limit (ln e = −∞ would give NaN).
pub fn damping_beta(restitution: f64) -> f64 {
    if restitution > 0.0 {
        let ln_e = restitution.ln();
        ln_e / (ln_e * ln_e + std::f64::consts::PI.powi(2)).sqrt()
    } else {
        -1.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn glass(e: f64) -> Material {
        Material {
            name: "glass".into(),
            density_kg_m3: 2500.0,
            youngs_modulus_pa: 5e6,
            poisson_ratio: 0.3,
            restitution: e,
            friction: 0.5,
        }
    }

    #[test]
    fn equal_materials_give_the_textbook_effective_moduli() {
        let m = glass(0.5);
        let pair = PairMaterial::between(&m, &m, PairRules::of(&m));
        approx::assert_relative_eq!(
            pair.effective_youngs_pa,
            5e6 / (2.0 * (1.0 - 0.09)),
            max_relative = 1e-14
        );
        approx::assert_relative_eq!(
            pair.effective_shear_pa,
            5e6 / (4.0 * 1.7 * 1.3),
            max_relative = 1e-14
        );
    }

    #[test]
    fn elastic_contacts_have_no_damping() {
        let m = glass(1.0);
        assert_eq!(
            PairMaterial::between(&m, &m, PairRules::of(&m)).damping_beta,
            0.0
        );
    }
}

#[cfg(test)]
mod pair_tests {
    use super::*;

    fn solid(name: &str, e_pa: f64, nu: f64) -> Material {
        Material {
            name: name.into(),
            density_kg_m3: 1000.0,
            youngs_modulus_pa: e_pa,
            poisson_ratio: nu,
            restitution: 0.9,
            friction: 0.1,
        }
    }

    #[test]
    fn unlike_materials_combine_their_compliances_and_take_the_pair_rules() {
        // Glass (63 GPa, 0.2) on steel (210 GPa, 0.3): E* = 1/(0.96/63e9 +
        // 0.91/210e9) = 51.1 GPa, G* = 1/(2·1.8·1.2/63e9 + 2·1.7·1.3/210e9).
        let (glass, steel) = (solid("glass", 63e9, 0.2), solid("steel", 210e9, 0.3));
        let rules = PairRules {
            restitution: 0.6,
            friction: 0.3,
        };
        let pair = PairMaterial::between(&glass, &steel, rules);
        let e_star = 1.0 / (0.96 / 63e9 + 0.91 / 210e9);
        let g_star = 1.0 / (4.32 / 63e9 + 4.42 / 210e9);
        approx::assert_relative_eq!(pair.effective_youngs_pa, e_star, max_relative = 1e-14);
        approx::assert_relative_eq!(pair.effective_shear_pa, g_star, max_relative = 1e-14);
        assert_eq!((pair.restitution, pair.friction), (0.6, 0.3));
        // Symmetric in the two materials.
        assert_eq!(PairMaterial::between(&steel, &glass, rules), pair);
        // β for e = 0.6: ln 0.6 / sqrt(ln² 0.6 + π²) = −0.160493.
        approx::assert_relative_eq!(pair.damping_beta, -0.160_493, max_relative = 1e-5);
    }
}

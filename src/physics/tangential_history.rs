//! The tangential history laws: a tangential spring integrated from the
//! relative tangential velocity and projected onto the contact plane every
//! step, bounded by Coulomb's law in one of two ways (`TangentialLaw`).

use super::contact::{Coefficients, ContactKinematics};
use super::Vec3;

/// How the tangential force is bounded by friction.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum TangentialLaw {
    /// LIGGGHTS' `tangential history` (`tangential_model_history.h`), for
    /// parity with it: the spring alone is capped at μ|Fn| (|Fn| even when
    /// the damped normal force is tensile); viscous damping is added only
    /// while sticking, after the cap, so the total can exceed μ|Fn|.
    #[default]
    Liggghts,
    /// Coulomb's bound on the whole tangential force: spring and dashpot
    /// together never exceed μ max(Fn, 0) (no friction under tension); at
    /// sliding the spring alone is set to the capped force (as Thornton et
    /// al. 2013 and Di Renzo & Di Maio 2005 store it), so the dashpot acts
    /// only while sticking. Rescaling it so that spring and dashpot give the
    /// cap (Luding 2008, LAMMPS `linear_history`) was tried: with a
    /// stiffness and a dashpot that grow with the overlap, it left the
    /// contact sticking below the cap while loading, and Chung & Ooi's
    /// test 6 came out 9 % off the gross-sliding limit β = x − 1, against
    /// 3 % here (docs/validation.md, "Contact suite").
    Coulomb,
}

impl TangentialLaw {
    pub fn name(&self) -> &'static str {
        match self {
            TangentialLaw::Liggghts => "liggghts",
            TangentialLaw::Coulomb => "coulomb",
        }
    }
}

pub struct TangentialResponse {
    pub force_n: Vec3,
    pub shear_m: Vec3,
    pub elastic_energy_j: f64,
}

impl TangentialLaw {
    /// The tangential force of a contact under this law, and the spring to
    /// keep. `shear_m` is the last step's spring; it is advanced by dt only
    /// when `update_history`.
    #[inline]
    pub fn respond(
        &self,
        k: &Coefficients,
        friction: f64,
        normal_force_n: f64,
        c: &ContactKinematics,
        shear_m: Vec3,
        (dt_s, update_history): (f64, bool),
    ) -> TangentialResponse {
        let mut shear = shear_m;
        if update_history {
            shear += c.tangential_velocity_m_s * dt_s;
            shear -= shear.dot(&c.normal) * c.normal;
        }
        let bound = (friction, normal_force_n);
        let force_n = match self {
            TangentialLaw::Liggghts => liggghts(k, bound, c, &mut shear, update_history),
            TangentialLaw::Coulomb => coulomb(k, bound, c, &mut shear, update_history),
        };
        TangentialResponse {
            force_n,
            shear_m: shear,
            elastic_energy_j: 0.5 * k.kt * shear.norm_squared(),
        }
    }
}

/// The tangential force; `shear` is rescaled at sliding (when
/// `update_history`). `bound`: the friction coefficient and the (damped)
/// normal force.
#[inline]
fn liggghts(
    k: &Coefficients,
    (friction, normal_force_n): (f64, f64),
    c: &ContactKinematics,
    shear: &mut Vec3,
    update_history: bool,
) -> Vec3 {
    let spring = -k.kt * *shear;
    let coulomb_limit = friction * normal_force_n.abs();
    // coulomb_limit >= 0, so sliding implies a non-zero spring force. The
    // squares are compared: most contacts stick, and need no square root.
    if spring.norm_squared() > coulomb_limit * coulomb_limit {
        let sliding = spring * (coulomb_limit / spring.norm());
        if update_history {
            *shear = -sliding / k.kt;
        }
        sliding
    } else {
        spring - k.gamma_t * c.tangential_velocity_m_s
    }
}

/// As `liggghts`.
#[inline]
fn coulomb(
    k: &Coefficients,
    (friction, normal_force_n): (f64, f64),
    c: &ContactKinematics,
    shear: &mut Vec3,
    update_history: bool,
) -> Vec3 {
    let damping = k.gamma_t * c.tangential_velocity_m_s;
    let trial = -k.kt * *shear - damping;
    let coulomb_limit = friction * normal_force_n.max(0.0);
    // coulomb_limit >= 0, so sliding implies a non-zero trial force (the
    // squares compared, as in `liggghts`).
    if trial.norm_squared() > coulomb_limit * coulomb_limit {
        let sliding = trial * (coulomb_limit / trial.norm());
        // The spring that alone gives the capped force (kt = 0 only without
        // overlap, where there is no force to keep).
        if update_history && k.kt > 0.0 {
            *shear = -sliding / k.kt;
        }
        sliding
    } else {
        trial
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn kinematics(tangential_m_s: Vec3) -> ContactKinematics {
        ContactKinematics {
            normal: Vec3::z(),
            overlap_m: 1e-6,
            normal_speed_m_s: -0.1,
            tangential_velocity_m_s: tangential_m_s,
            lever_arm_m: 1e-3,
            effective_radius_m: 1e-3,
            effective_mass_kg: 1e-5,
        }
    }

    const K: Coefficients = Coefficients {
        kn: 1e4,
        kt: 2e4,
        gamma_n: 0.5,
        gamma_t: 0.8,
        normal_energy_j: 0.0,
    };

    #[test]
    fn the_coulomb_law_never_exceeds_mu_times_the_compressive_normal_force() {
        let friction = 0.4;
        let mut sliding = 0;
        for (fn_n, v, spring) in [
            (1.0, Vec3::new(0.5, 0.0, 0.0), Vec3::new(-1e-4, 0.0, 0.0)),
            (1.0, Vec3::new(-3.0, 1.0, 0.0), Vec3::new(2e-5, 0.0, 0.0)),
            (0.2, Vec3::new(0.0, 2.0, 0.0), Vec3::zeros()),
        ] {
            let c = kinematics(v);
            let r = TangentialLaw::Coulomb.respond(&K, friction, fn_n, &c, spring, (1e-6, true));
            assert!(
                r.force_n.norm() <= friction * fn_n * (1.0 + 1e-12),
                "|Ft| = {} > μFn = {}",
                r.force_n.norm(),
                friction * fn_n
            );
            // At sliding the kept spring alone gives the capped force back.
            if r.force_n.norm() >= friction * fn_n * (1.0 - 1e-12) {
                let back = -K.kt * r.shear_m;
                assert!((back - r.force_n).norm() <= 1e-12 * r.force_n.norm());
                sliding += 1;
            }
        }
        // All three slide (the last, with no spring yet, by its dashpot).
        assert_eq!(sliding, 3);
    }

    #[test]
    fn the_liggghts_law_exceeds_the_bound_while_its_spring_sticks() {
        // Spring 0.31 N under μFn = 0.4 N (sticking), dashpot 0.4 N the same
        // way: LIGGGHTS adds the dashpot after its cap (what issue 26
        // measured), the Coulomb law caps the sum.
        let c = kinematics(Vec3::new(0.5, 0.0, 0.0));
        let spring = Vec3::new(1.5e-5, 0.0, 0.0);
        let l = TangentialLaw::Liggghts.respond(&K, 0.4, 1.0, &c, spring, (1e-6, true));
        assert!((l.force_n.norm() - 0.71).abs() < 1e-9, "{:?}", l.force_n);
        let r = TangentialLaw::Coulomb.respond(&K, 0.4, 1.0, &c, spring, (1e-6, true));
        assert!((r.force_n.norm() - 0.4).abs() < 1e-12, "{:?}", r.force_n);
    }

    #[test]
    fn the_coulomb_law_has_no_friction_under_tension_and_the_liggghts_law_has() {
        let c = kinematics(Vec3::new(0.1, 0.0, 0.0));
        // kt ξ = 2 N, beyond LIGGGHTS' cap of 0.5 × |−1 N|.
        let spring = Vec3::new(1e-4, 0.0, 0.0);
        let coulomb = TangentialLaw::Coulomb.respond(&K, 0.5, -1.0, &c, spring, (1e-6, true));
        assert_eq!(coulomb.force_n, Vec3::zeros());
        let liggghts = TangentialLaw::Liggghts.respond(&K, 0.5, -1.0, &c, spring, (1e-6, true));
        assert!(
            (liggghts.force_n.norm() - 0.5).abs() < 1e-12,
            "{:?}",
            liggghts.force_n
        );
    }

    #[test]
    fn both_laws_agree_while_sticking() {
        let c = kinematics(Vec3::new(1e-3, 0.0, 0.0));
        let spring = Vec3::new(1e-7, 0.0, 0.0);
        let a = TangentialLaw::Coulomb.respond(&K, 0.5, 10.0, &c, spring, (1e-6, true));
        let b = TangentialLaw::Liggghts.respond(&K, 0.5, 10.0, &c, spring, (1e-6, true));
        // Spring and dashpot, unbounded: -kt ξ - γt vt.
        let expected = -K.kt * (spring + c.tangential_velocity_m_s * 1e-6)
            - K.gamma_t * c.tangential_velocity_m_s;
        assert!((a.force_n - expected).norm() < 1e-15);
        assert!((b.force_n - expected).norm() < 1e-15);
        assert_eq!(a.shear_m, b.shear_m);
    }

    /// The spring stays in the tangent plane: a spring with a component
    /// along the normal (the normal turned since the last step) loses it at
    /// the update (cargo-mutants: `-=` into `+=`, doubling it, passed every
    /// test; the contact tests' normals barely turn).
    #[test]
    fn an_updated_spring_lies_in_the_tangent_plane() {
        let c = kinematics(Vec3::new(0.2, 0.0, 0.0));
        let spring = Vec3::new(1e-7, 0.0, 3e-7);
        for law in [TangentialLaw::Liggghts, TangentialLaw::Coulomb] {
            // kt |ξ| = 2e-3 N, far under μ Fn = 5 N: sticking.
            let r = law.respond(&K, 0.5, 10.0, &c, spring, (1e-6, true));
            assert_eq!(r.shear_m.z, 0.0, "{law:?}: {:?}", r.shear_m);
            assert!(
                (r.shear_m.x - 3e-7).abs() < 1e-20,
                "{law:?}: {:?}",
                r.shear_m
            );
        }
    }

    /// A frictionless contact (μ = 0) with no spring and no tangential
    /// motion has no tangential force: not sliding, so not the NaN of 0/0
    /// (cargo-mutants: sliding tested with `>=` instead of `>` passed every
    /// test, in both laws).
    #[test]
    fn a_frictionless_contact_at_rest_has_no_tangential_force() {
        let c = kinematics(Vec3::zeros());
        for law in [TangentialLaw::Liggghts, TangentialLaw::Coulomb] {
            let r = law.respond(&K, 0.0, 1.0, &c, Vec3::zeros(), (1e-6, true));
            assert_eq!(r.force_n, Vec3::zeros(), "{law:?}");
            assert_eq!(r.shear_m, Vec3::zeros(), "{law:?}");
        }
    }

    /// At sliding, with the history advancing, LIGGGHTS' law keeps the
    /// spring that gives the cap, kt |ξ| = μ |Fn| (cargo-mutants: ξ =
    /// −F kt instead of −F / kt passed every test).
    #[test]
    fn the_liggghts_law_keeps_its_spring_at_the_cap_when_sliding() {
        let c = kinematics(Vec3::new(0.5, 0.0, 0.0));
        // kt |ξ| = 2 N beyond μ Fn = 0.4 N.
        let spring = Vec3::new(1e-4, 0.0, 0.0);
        let r = TangentialLaw::Liggghts.respond(&K, 0.4, 1.0, &c, spring, (1e-6, true));
        assert!((r.force_n.norm() - 0.4).abs() < 1e-12, "{:?}", r.force_n);
        assert!(
            (K.kt * r.shear_m.norm() - 0.4).abs() < 1e-12,
            "{:?}",
            r.shear_m
        );
    }

    /// The Coulomb law rescales its spring at sliding only when the history
    /// advances (a setup evaluation leaves it as it was), and a contact with
    /// no tangential stiffness keeps a finite spring (cargo-mutants: `&&`
    /// into `||` rescaled it at setup; `kt > 0` into `>=` divided by zero).
    #[test]
    fn the_coulomb_law_rescales_its_spring_only_when_its_history_advances() {
        let c = kinematics(Vec3::new(1.0, 0.0, 0.0));
        // Trial force 2.8 N beyond μ Fn = 0.4 N.
        let spring = Vec3::new(1e-4, 0.0, 0.0);
        let setup = TangentialLaw::Coulomb.respond(&K, 0.4, 1.0, &c, spring, (1e-6, false));
        assert_eq!(setup.shear_m, spring);
        assert!((setup.force_n.norm() - 0.4).abs() < 1e-12);
        // The dashpot alone, 0.8 N, slides.
        let no_spring = Coefficients { kt: 0.0, ..K };
        let r = TangentialLaw::Coulomb.respond(&no_spring, 0.4, 1.0, &c, spring, (1e-6, true));
        assert!(r.shear_m.iter().all(|x| x.is_finite()), "{:?}", r.shear_m);
        assert!((r.force_n.norm() - 0.4).abs() < 1e-12, "{:?}", r.force_n);
    }
}

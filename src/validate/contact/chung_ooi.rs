//! The tests of Chung & Ooi (2011) the suite runs: their materials,
//! impacts and the rows each adds to the gate.

use super::impact::{solid, Impact, Outcome, Solid, Target};
use super::runner::Runner;
use super::{paper, Gate};
use crate::error::Result;
use crate::physics::Vec3;

/// The materials of the tests (E in Pa, ν, ρ in kg/m³), as Kratos,
/// LIGGGHTS-PFM and YADE set them up (paper.rs).
const GLASS: Solid = solid("glass", 4.8e10, 0.20, 2800.0);
const LIMESTONE: Solid = solid("limestone", 2.0e10, 0.25, 2500.0);
const ALLOY_T2: Solid = solid("aluminium-alloy", 7.0e10, 0.30, 2699.0);
const MAGNESIUM: Solid = solid("magnesium-alloy", 4.0e10, 0.35, 1800.0);
const ALUMINA: Solid = solid("aluminium-oxide", 3.8e11, 0.23, 4000.0);
const CAST_IRON: Solid = solid("cast-iron", 1.0e11, 0.25, 7000.0);
const ALLOY: Solid = solid("aluminium-alloy", 7.0e10, 0.33, 2700.0);
const NYLON: Solid = solid("nylon", 2.5e9, 0.40, 1000.0);
const COPPER: Solid = solid("copper", 1.2e11, 0.35, 8900.0);
const STEEL: Solid = solid("steel", 2.08e11, 0.30, 7850.0);
const POLYETHYLENE: Solid = solid("polyethylene", 1.0e9, 0.40, 1400.0);

/// A sphere falling on the plane (or its mirror image) along −z.
fn normal_impact(
    solid: Solid,
    radius_m: f64,
    speed_m_s: f64,
    restitution: f64,
    target: Target,
) -> Impact {
    Impact {
        solid,
        radius_m,
        restitution,
        friction: 0.0,
        target,
        velocity_m_s: Vec3::new(0.0, 0.0, -speed_m_s),
        spin_rad_s: Vec3::zeros(),
        tangential: "liggghts",
    }
}

/// Tests 1 and 2: elastic normal impacts against Hertz (δ_max, F_max =
/// 4/3 E* √R* δ_max^(3/2) at the turning point, t_c).
pub(super) fn hertz_tests(gate: &mut Gate, engine: &Runner) -> Result<()> {
    let cases = [
        (
            "chung-ooi-1-glass",
            normal_impact(GLASS, 0.010, 10.0, 1.0, Target::MirroredSphere),
        ),
        (
            "chung-ooi-1-limestone",
            normal_impact(LIMESTONE, 0.010, 10.0, 1.0, Target::MirroredSphere),
        ),
        (
            "chung-ooi-2-aluminium-alloy",
            normal_impact(ALLOY_T2, 0.10, 0.2, 1.0, Target::RigidPlane),
        ),
        (
            "chung-ooi-2-magnesium-alloy",
            normal_impact(MAGNESIUM, 0.10, 0.2, 1.0, Target::RigidPlane),
        ),
    ];
    for (case, impact) in cases {
        let out = engine.run(&impact)?;
        let (e_star, r_star, m_star) = impact.effective();
        let v = impact.normal_speed_m_s();
        let delta = (15.0 * m_star * v * v / (16.0 * e_star * r_star.sqrt())).powf(0.4);
        let force = 4.0 / 3.0 * e_star * r_star.sqrt() * delta.powf(1.5);
        let hertz = "Hertz theory";
        gate.value(
            case,
            ("contact_time", "contact_time_s"),
            "liggghts",
            out.contact_time_s,
            impact.hertz_contact_time_s(),
            hertz,
        )?;
        gate.value(
            case,
            ("max_overlap", "max_overlap_m"),
            "liggghts",
            out.max_overlap_m,
            delta,
            hertz,
        )?;
        gate.value(
            case,
            ("max_force", "max_force_n"),
            "liggghts",
            out.max_force_n,
            force,
            hertz,
        )?;
    }
    Ok(())
}

/// Test 3: the coefficient of restitution comes back as given, from 0 to 1.
pub(super) fn restitution_test(gate: &mut Gate, engine: &Runner) -> Result<()> {
    for solid in [ALUMINA, CAST_IRON] {
        // e = 0 is not among them: at β = −1 the damped spring lets the
        // sphere go slowly (7.5e-3 of the impact speed after three contact
        // times), so no finite run measures 0.
        for e in [0.05, 0.2, 0.4, 0.6, 0.8, 1.0] {
            let impact = normal_impact(solid, 0.0025, 3.9, e, Target::RigidPlane);
            let out = engine.run(&impact)?;
            let restitution = out.velocity_m_s.z / 3.9;
            let case = format!("chung-ooi-3-{}", solid.name);
            gate.value(
                &case,
                ("restitution", &format!("restitution_at_e_{e}")),
                "liggghts",
                restitution,
                e,
                "the input e (LIGGGHTS' damping)",
            )?;
        }
    }
    Ok(())
}

/// Test 4: oblique impacts of alumina at 3.9 m/s, e = 0.98, μ = 0.092,
/// against the paper's curves (at the paper's own angles).
pub(super) fn oblique_test(gate: &mut Gate, engine: &Runner) -> Result<()> {
    let (r, speed, e, mu) = (0.0025, 3.9, 0.98, 0.092);
    let case = "chung-ooi-4-aluminium-oxide";
    let source = "Chung & Ooi (2011) fig., digitized by Kratos";
    for &law in engine.laws() {
        let run = |angle_deg: f64| -> Result<(f64, Outcome)> {
            let theta = angle_deg.to_radians();
            let impact = Impact {
                solid: ALUMINA,
                radius_m: r,
                restitution: e,
                friction: mu,
                target: Target::RigidPlane,
                velocity_m_s: Vec3::new(speed * theta.sin(), 0.0, -speed * theta.cos()),
                spin_rad_s: Vec3::zeros(),
                tangential: law,
            };
            Ok((theta, engine.run(&impact)?))
        };
        let degrees = "incident angle from the normal (deg)";
        let (mut pairs, mut limit, mut drawn) = (Vec::new(), Vec::new(), Vec::new());
        for &(angle, paper) in paper::T4_ALUMINA_TANGENTIAL_RESTITUTION {
            let (theta, out) = run(angle)?;
            let e_t = out.velocity_m_s.x / (speed * theta.sin());
            pairs.push((e_t, paper));
            drawn.push((angle, e_t));
            // Gross sliding (tan θ >= 3.5 μ (1 + e), θ >= 32.5°): the
            // rigid-body result 1 − μ (1 + e) / tan θ.
            if angle > 35.0 {
                limit.push((e_t, 1.0 - mu * (1.0 + e) / theta.tan()));
            }
        }
        gate.curve(case, "t4_tangential_restitution", law, &pairs, source)?;
        gate.figure(
            (
                "test 4, alumina: tangential restitution",
                degrees,
                "v_t' / v_t (1)",
            ),
            law,
            drawn,
            paper::T4_ALUMINA_TANGENTIAL_RESTITUTION,
        );
        gate.curve(
            case,
            "t4_tangential_restitution_sliding_limit",
            law,
            &limit,
            "rigid-body gross sliding",
        )?;
        let (mut pairs, mut drawn) = (Vec::new(), Vec::new());
        for &(angle, paper) in paper::T4_ALUMINA_REBOUND_SPIN {
            let (_, out) = run(angle)?;
            // The paper's sign: negative for the forward-rolling spin.
            pairs.push((-out.spin_rad_s.y, paper));
            drawn.push((angle, -out.spin_rad_s.y));
        }
        gate.curve(case, "t4_rebound_spin", law, &pairs, source)?;
        gate.figure(
            (
                "test 4, alumina: spin after the impact",
                degrees,
                "ω' (rad/s)",
            ),
            law,
            drawn,
            paper::T4_ALUMINA_REBOUND_SPIN,
        );
        let (mut pairs, mut drawn) = (Vec::new(), Vec::new());
        for &(angle, paper) in paper::T4_ALUMINA_REBOUND_ANGLE {
            let (_, out) = run(angle)?;
            let contact_point = out.velocity_m_s.x - r * out.spin_rad_s.y;
            let rebound = contact_point.atan2(out.velocity_m_s.z).to_degrees();
            pairs.push((rebound, paper));
            drawn.push((angle, rebound));
        }
        gate.curve(case, "t4_rebound_angle", law, &pairs, source)?;
        gate.figure(
            (
                "test 4, alumina: rebound angle of the contact point",
                degrees,
                "rebound angle (deg)",
            ),
            law,
            drawn,
            paper::T4_ALUMINA_REBOUND_ANGLE,
        );
    }
    Ok(())
}

/// Test 5: a 10 µm sphere hits the plane at V_n = 5 m/s with a tangential
/// velocity V_st and no spin (e = 1, μ = 0.3), at the paper's own
/// Ψ1 = V_st / (μ V_n): the contact point's Ψ2 = V_st' / (μ V_n') and the
/// spin R ω' / (μ V_n) against the paper, and where the contact slides
/// throughout (Ψ1 > 7) against the rigid-body limits Ψ2 = Ψ1 − 7 and
/// R ω' / (μ V_n) = −5 (friction's impulse μ (1 + e) m V_n).
pub(super) fn tangential_velocity_test(gate: &mut Gate, engine: &Runner) -> Result<()> {
    let (r, v_n, e, mu) = (1.0e-5, 5.0, 1.0, 0.3);
    let source = "Chung & Ooi (2011) fig., digitized by Kratos";
    let curves = [
        (STEEL, paper::T5_STEEL_RECOIL, paper::T5_STEEL_SPIN),
        (
            POLYETHYLENE,
            paper::T5_POLYETHYLENE_RECOIL,
            paper::T5_POLYETHYLENE_SPIN,
        ),
    ];
    let incident = "Ψ1 = V_st / (μ V_n) (1)";
    const SLIDING_FROM: f64 = 5.5;
    for (solid, recoil_paper, spin_paper) in curves {
        let case = format!("chung-ooi-5-{}", solid.name);
        for &law in engine.laws() {
            let run = |psi1: f64| -> Result<Outcome> {
                engine.run(&Impact {
                    solid,
                    radius_m: r,
                    restitution: e,
                    friction: mu,
                    target: Target::RigidPlane,
                    velocity_m_s: Vec3::new(psi1 * mu * v_n, 0.0, -v_n),
                    spin_rad_s: Vec3::zeros(),
                    tangential: law,
                })
            };
            // Rigid-body sliding needs V_st >= 7/2 μ (1 + e) V_n: Ψ1 >= 7.
            let sliding_throughout = |psi1: f64| psi1 > 7.0;
            let (mut sliding, mut whole, mut limit, mut drawn) =
                (Vec::new(), Vec::new(), Vec::new(), Vec::new());
            for &(psi1, paper) in recoil_paper {
                let out = run(psi1)?;
                let contact_point = out.velocity_m_s.x - r * out.spin_rad_s.y;
                let psi2 = contact_point / (mu * out.velocity_m_s.z);
                whole.push((psi2, paper));
                drawn.push((psi1, psi2));
                // Sliding throughout from Ψ1 = 6 in every code (see
                // reference/contact.toml).
                if psi1 > SLIDING_FROM {
                    sliding.push((psi2, paper));
                }
                if sliding_throughout(psi1) {
                    limit.push((psi2, psi1 - 7.0));
                }
            }
            gate.curve(&case, "t5_recoil", law, &sliding, source)?;
            gate.curve(&case, "t5_recoil_whole_curve", law, &whole, source)?;
            gate.curve(
                &case,
                "t5_recoil_sliding_limit",
                law,
                &limit,
                "rigid-body gross sliding",
            )?;
            let title = format!("test 5, {}: recoil of the contact point", solid.name);
            let axes = (incident, "Ψ2 = V_st' / (μ V_n') (1)");
            gate.figure((&title, axes.0, axes.1), law, drawn, recoil_paper);
            let (mut sliding, mut whole, mut limit, mut drawn) =
                (Vec::new(), Vec::new(), Vec::new(), Vec::new());
            for &(psi1, paper) in spin_paper {
                let out = run(psi1)?;
                // The paper's sign: negative for the spin friction gives.
                let spin = -r * out.spin_rad_s.y / (mu * v_n);
                whole.push((spin, paper));
                drawn.push((psi1, spin));
                if psi1 > SLIDING_FROM {
                    sliding.push((spin, paper));
                }
                if sliding_throughout(psi1) {
                    limit.push((spin, -2.5 * (1.0 + e)));
                }
            }
            gate.curve(&case, "t5_rebound_spin", law, &sliding, source)?;
            gate.curve(&case, "t5_rebound_spin_whole_curve", law, &whole, source)?;
            gate.curve(
                &case,
                "t5_rebound_spin_sliding_limit",
                law,
                &limit,
                "rigid-body gross sliding",
            )?;
            let title = format!("test 5, {}: spin after the impact", solid.name);
            let axes = (incident, "R ω' / (μ V_n) (1)");
            gate.figure((&title, axes.0, axes.1), law, drawn, spin_paper);
        }
    }
    Ok(())
}

/// Test 6: a spinning sphere dropped at V_n = 0.2 m/s, e = 0.5, μ = 0.4:
/// the contact point's tangential restitution and rebound against the
/// paper (run at the paper's own x), and the gross-sliding limit
/// β = x − 1 (x < 1).
pub(super) fn spin_test(gate: &mut Gate, engine: &Runner) -> Result<()> {
    let curves = [
        (ALLOY, paper::T6_ALLOY_BETA, paper::T6_ALLOY_REBOUND_TANGENT),
        (NYLON, paper::T6_NYLON_BETA, paper::T6_NYLON_REBOUND_TANGENT),
    ];
    spin_impacts(gate, engine, 6, |_| Target::RigidPlane, &curves)
}

/// Test 8: test 6's impacts on a sphere of 5 times the radius, 1000 times
/// as dense and as stiff (the paper's case A), at rest: the same curves
/// within the paper's digitizing, since E*, m* are nearly the small
/// sphere's and only R* changes, which the dimensionless β(x) does not see.
pub(super) fn large_sphere_test(gate: &mut Gate, engine: &Runner) -> Result<()> {
    let curves = [
        (ALLOY, paper::T8_ALLOY_BETA, paper::T8_ALLOY_REBOUND_TANGENT),
        (NYLON, paper::T8_NYLON_BETA, paper::T8_NYLON_REBOUND_TANGENT),
    ];
    let large = |s: Solid| Target::Sphere {
        solid: solid(
            s.name,
            1000.0 * s.youngs_modulus_pa,
            s.poisson_ratio,
            1000.0 * s.density_kg_m3,
        ),
        radius_m: 0.5,
    };
    spin_impacts(gate, engine, 8, large, &curves)
}

/// A paper curve: (x, y) points.
type Curve = &'static [(f64, f64)];

/// Tests 6 and 8: a sphere of radius 0.1 m spinning about y meets `target`
/// at V_n = 0.2 m/s, e = 0.5, μ = 0.4, at the paper's own x values; the
/// quantities are named t6_… or t8_….
fn spin_impacts(
    gate: &mut Gate,
    engine: &Runner,
    test: u8,
    target: impl Fn(Solid) -> Target,
    curves: &[(Solid, Curve, Curve)],
) -> Result<()> {
    let (r, v_n, e, mu) = (0.10, 0.2, 0.5, 0.4);
    let source = "Chung & Ooi (2011) fig., digitized by Kratos";
    let q = |name: &str| format!("t{test}_{name}");
    for &(solid, beta_paper, rebound_paper) in curves {
        let case = format!("chung-ooi-{test}-{}", solid.name);
        for &law in engine.laws() {
            // Spin −ω0 about y: the contact point moves along +x at R ω0.
            let run = |contact_speed: f64| -> Result<Outcome> {
                engine.run(&Impact {
                    solid,
                    radius_m: r,
                    restitution: e,
                    friction: mu,
                    target: target(solid),
                    velocity_m_s: Vec3::new(0.0, 0.0, -v_n),
                    spin_rad_s: Vec3::new(0.0, -contact_speed / r, 0.0),
                    tangential: law,
                })
            };
            let contact_point = |o: &Outcome| o.velocity_m_s.x - r * o.spin_rad_s.y;
            let (mut whole, mut sliding) = (Vec::new(), Vec::new());
            let (mut transition, mut limit, mut drawn) = (Vec::new(), Vec::new(), Vec::new());
            for &(x, paper) in beta_paper {
                let v_st = 3.5 * mu * (1.0 + e) * v_n / x;
                let beta = -contact_point(&run(v_st)?) / v_st;
                whole.push((beta, paper));
                drawn.push((x, beta));
                // x < 0.6: sliding throughout; up to 1, the transition.
                if x < 0.6 {
                    sliding.push((beta, paper));
                }
                if x < 1.0 {
                    transition.push((beta, paper));
                    limit.push((beta, x - 1.0));
                }
            }
            gate.curve(&case, &q("beta"), law, &sliding, source)?;
            gate.curve(
                &case,
                &q("beta_to_the_transition"),
                law,
                &transition,
                source,
            )?;
            gate.curve(&case, &q("beta_whole_curve"), law, &whole, source)?;
            let title = format!(
                "test {test}, {}: tangential restitution of the contact point",
                solid.name
            );
            gate.figure(
                (&title, "x = 3.5 μ (1 + e) V_n / V_st (1)", "β (1)"),
                law,
                drawn,
                beta_paper,
            );
            gate.curve(
                &case,
                &q("beta_sliding_limit"),
                law,
                &limit,
                "rigid-body gross sliding",
            )?;
            let (mut whole, mut sliding, mut drawn) = (Vec::new(), Vec::new(), Vec::new());
            for &(incident, paper) in rebound_paper {
                let out = run(incident * v_n)?;
                let rebound = contact_point(&out) / out.velocity_m_s.z;
                whole.push((rebound, paper));
                drawn.push((incident, rebound));
                // Past 3.5 μ (1 + e) = 2.1: sliding throughout.
                if incident > 2.1 {
                    sliding.push((rebound, paper));
                }
            }
            gate.curve(&case, &q("rebound_tangent"), law, &sliding, source)?;
            gate.curve(
                &case,
                &q("rebound_tangent_whole_curve"),
                law,
                &whole,
                source,
            )?;
            let title = format!("test {test}, {}: rebound of the contact point", solid.name);
            let axes = ("V_st / V_n (1)", "V_st' / V_n' (1)");
            gate.figure((&title, axes.0, axes.1), law, drawn, rebound_paper);
        }
    }
    Ok(())
}

/// Test 7: two equal spheres head-on, spinning oppositely about the same
/// axis, so their surfaces move together at the contact: no slip, no
/// tangential force, the spin and the tangential velocity unchanged.
pub(super) fn no_slip_test(gate: &mut Gate, engine: &Runner) -> Result<()> {
    for solid in [ALLOY, COPPER] {
        let case = format!("chung-ooi-7-{}", solid.name);
        for &law in engine.laws() {
            for omega in [0.175, 2.0, 22.9] {
                let out = engine.run(&Impact {
                    solid,
                    radius_m: 0.10,
                    restitution: 0.5,
                    friction: 0.4,
                    target: Target::MirroredSphere,
                    velocity_m_s: Vec3::new(0.0, 0.0, -0.2),
                    spin_rad_s: Vec3::new(0.0, omega, 0.0),
                    tangential: law,
                })?;
                let no_slip = "no relative slip: the spin is kept";
                gate.value(
                    &case,
                    ("t7_spin_ratio", &format!("t7_spin_ratio_at_{omega}_rad_s")),
                    law,
                    out.spin_rad_s.y / omega,
                    1.0,
                    no_slip,
                )?;
                gate.value(
                    &case,
                    (
                        "t7_tangential_speed",
                        &format!("t7_tangential_speed_at_{omega}_rad_s"),
                    ),
                    law,
                    out.velocity_m_s.x.abs() / 0.2,
                    0.0,
                    no_slip,
                )?;
            }
        }
    }
    Ok(())
}

//! The verification cases of MFiX-DEM that talus's physics expresses (the
//! cases LAMMPS' granular verification suite is built on): a sphere
//! bouncing on the floor, whose apex heights converge to the hard-sphere
//! limit e^(2k) h0 as the contact stiffens; two spheres stacked on the
//! floor under gravity, or squeezed between it and a ceiling, whose
//! overlaps settle to Hertz's; a sphere thrown
//! along the floor without spin, which slides, slowing at μ g, until it
//! rolls at 5/7 of its speed from t* = 2 v0 / (7 μ g). Each is a scenario
//! run on the chosen engine; the reference codes' stored runs hold the
//! impacts only, so these rows carry theory alone.

use std::f64::consts::PI;
use std::fmt::Write as _;

use super::runner::Runner;
use super::Gate;
use crate::error::{Error, Result};
use crate::metrics::impact::hertz_impact;
use crate::record::RunRecord;
use crate::scenario::Scenario;

const G: f64 = 9.81;
const DENSITY: f64 = 2500.0;
const POISSON: f64 = 0.3;

fn mass_kg(radius_m: f64) -> f64 {
    DENSITY * 4.0 / 3.0 * PI * radius_m.powi(3)
}

/// E* of two bodies of the same material (a sphere and the floor, or two
/// spheres): E / (2 (1 − ν²)).
fn effective_modulus(youngs_modulus_pa: f64) -> f64 {
    youngs_modulus_pa / (2.0 * (1.0 - POISSON * POISSON))
}

/// Hertz's overlap under a static load: F = 4/3 E* √R* δ^(3/2).
fn hertz_overlap_m(load_n: f64, e_star: f64, r_star: f64) -> f64 {
    (3.0 * load_n / (4.0 * e_star * r_star.sqrt())).powf(2.0 / 3.0)
}

/// A scenario of spheres (rows of `id,x_m,y_m,z_m,r_m,vx_m_s`) on the
/// floor z = 0 (and under a ceiling, where given), under gravity −z or
/// none, all of one material.
struct Setup {
    name: &'static str,
    gravity: bool,
    /// A second plane facing down at this height.
    ceiling_m: Option<f64>,
    youngs_modulus_pa: f64,
    restitution: f64,
    friction: f64,
    spheres: Vec<(f64, f64, f64)>,
    dt_s: f64,
    duration_s: f64,
    sample_interval_s: f64,
    tangential: &'static str,
}

impl Setup {
    fn files(&self) -> (String, String) {
        let mut csv = String::from("id,x_m,y_m,z_m,r_m,vx_m_s,vy_m_s,vz_m_s\n");
        for (id, &(z, r, vx)) in self.spheres.iter().enumerate() {
            let _ = writeln!(csv, "{id},0,0,{z:e},{r:e},{vx:e},0,0");
        }
        let top = self.spheres.iter().map(|s| s.0 + s.1).fold(0.0, f64::max);
        let ids: Vec<String> = (0..self.spheres.len()).map(|i| i.to_string()).collect();
        let ceiling = self.ceiling_m.map_or(String::new(), |z| {
            format!("[[walls]]\nname = \"ceiling\"\n[walls.shape]\nkind = \"plane\"\npoint_m = [0.0, 0.0, {z:e}]\nnormal = [0.0, 0.0, -1.0]\n")
        });
        let text = format!(
            "name = \"{name}\"\ngravity_m_s2 = [0.0, 0.0, {g}]\n[domain]\nmin_m = [-0.05, -0.02, -0.01]\nmax_m = [0.15, 0.02, {z_max:e}]\n[materials.glass]\ndensity_kg_m3 = {DENSITY:e}\nyoungs_modulus_pa = {e:e}\npoisson_ratio = {POISSON}\nrestitution = {rest}\nfriction = {mu}\n[particles]\nmaterial = \"glass\"\nfile = \"spheres.csv\"\n[[walls]]\nname = \"floor\"\n[walls.shape]\nkind = \"plane\"\npoint_m = [0.0, 0.0, 0.0]\nnormal = [0.0, 0.0, 1.0]\n{ceiling}[run]\ndt_s = {dt:e}\nduration_s = {duration:e}\n[run.model]\nkind = \"hertz-mindlin\"\ntangential = \"{law}\"\n[output]\nsample_interval_s = {sample:e}\ntrajectory_ids = [{ids}]\n",
            name = self.name,
            g = if self.gravity { -G } else { 0.0 },
            z_max = 1.5 * top + 0.01,
            e = self.youngs_modulus_pa,
            rest = self.restitution,
            mu = self.friction,
            dt = self.dt_s,
            duration = self.duration_s,
            law = self.tangential,
            sample = self.sample_interval_s,
            ids = ids.join(", "),
        );
        (text, csv)
    }

    fn run(&self, engine: &Runner) -> Result<Option<(Scenario, RunRecord)>> {
        let (text, csv) = self.files();
        engine.run_scenario(&text, &csv)
    }
}

/// The bouncing sphere: r = 5 mm dropped from rest with its lowest point
/// h0 = 5 cm above the floor, e = 0.9, frictionless.
const BOUNCE_RADIUS_M: f64 = 0.005;
const BOUNCE_DROP_M: f64 = 0.05;
const BOUNCE_RESTITUTION: f64 = 0.9;
const BOUNCES: usize = 4;
/// Young's moduli of the two runs. (At 5e8 Pa the f32 engine's rounding
/// of v += g dt over its 640 000 steps, about 2e-3 of the fourth apex, is
/// larger than the soft contact's bound: 1.7 times it on lavapipe, where
/// the f64 engine reads 0.65.)
const BOUNCE_MODULI_PA: [f64; 2] = [5e6, 5e7];

/// The apex heights (lowest point above the floor) after each bounce:
/// the largest height between the samples where v_z turns negative.
fn apex_heights_m(record: &RunRecord, radius_m: f64) -> Vec<f64> {
    record
        .trajectories
        .windows(2)
        .filter(|w| w[0].sphere.velocity_m_s.z > 0.0 && w[1].sphere.velocity_m_s.z <= 0.0)
        .map(|w| w[0].sphere.position_m.z.max(w[1].sphere.position_m.z) - radius_m)
        .collect()
}

/// MFiX-DEM's bouncing particle. A hard sphere rebounds at e times its
/// impact speed, so its k-th apex is e^(2k) h0. A soft contact lasts t_c,
/// during which gravity also acts, and the dashpot dissipates along a path
/// gravity has changed: to first order the energy a bounce keeps changes
/// by (1 − e²) g t_c / v (the dissipated fraction times the relative
/// change of the path), so after k bounces the apex is within
/// Σ_j (1 − e²) g t_c(v_j) / v_j of e^(2k) h0, a bound that falls as
/// t_c ∝ E^(−2/5). Gated: the largest deviation over the bounces, over
/// that bound, at two stiffnesses 10 times apart: the apexes converge to
/// the hard sphere's as the bound does.
pub(super) fn bounce_test(gate: &mut Gate, engine: &Runner) -> Result<()> {
    let (r, h0, e) = (BOUNCE_RADIUS_M, BOUNCE_DROP_M, BOUNCE_RESTITUTION);
    let m = mass_kg(r);
    let v0 = (2.0 * G * h0).sqrt();
    let case = "mfix-bounce";
    // The apex is read between samples: g (0.1 ms)² / 8 = 1.2e-8 m, 6e-7
    // of the lowest apex.
    const SAMPLE_S: f64 = 1e-4;
    for youngs in BOUNCE_MODULI_PA {
        let e_star = effective_modulus(youngs);
        let t_c = |v: f64| hertz_impact(m, r, e_star, v).contact_time_s;
        // Up to just past the last apex: the fall, then a flight of
        // 2 e^j v0 / g after each bounce but the last, half of it after.
        let flights: f64 = (1..BOUNCES).map(|j| 2.0 * e.powi(j as i32) * v0 / G).sum();
        let duration = v0 / G + flights + e.powi(BOUNCES as i32) * v0 / G + 0.01;
        let duration = (duration / SAMPLE_S).ceil() * SAMPLE_S;
        let setup = Setup {
            name: "mfix-bounce",
            gravity: true,
            ceiling_m: None,
            youngs_modulus_pa: youngs,
            restitution: e,
            friction: 0.0,
            spheres: vec![(r + h0, r, 0.0)],
            // At most t_c / 200, a whole number of steps per sample.
            dt_s: SAMPLE_S / (SAMPLE_S / (t_c(v0) / 200.0)).ceil(),
            duration_s: duration,
            sample_interval_s: SAMPLE_S,
            tangential: "liggghts",
        };
        let Some((_, record)) = setup.run(engine)? else {
            return Ok(());
        };
        let apexes = apex_heights_m(&record, r);
        if apexes.len() < BOUNCES {
            return Err(Error::Simulation {
                time_s: duration,
                message: format!(
                    "the bouncing sphere (E = {youngs:e} Pa) made {} apexes, not {BOUNCES}",
                    apexes.len()
                ),
                fix: "see validate::contact::mfix::bounce_test".into(),
            });
        }
        let mut bound = 0.0;
        let mut worst: f64 = 0.0;
        for (k, apex) in apexes.iter().take(BOUNCES).enumerate() {
            let v_impact = e.powi(k as i32) * v0;
            bound += (1.0 - e * e) * G * t_c(v_impact) / v_impact;
            let deviation = (apex / (e.powi(2 * (k as i32 + 1)) * h0) - 1.0).abs();
            worst = worst.max(deviation / bound);
        }
        gate.value(
            case,
            (
                "bounce_apex_deviation",
                &format!("apex deviation from e^(2k) h0 over its bound, E = {youngs:e} Pa"),
            ),
            "liggghts",
            worst,
            0.0,
            "hard-sphere limit, first-order soft-contact bound",
        )?;
    }
    Ok(())
}

/// The final height of sphere `id`.
fn final_z_m(scenario: &Scenario, record: &RunRecord, id: usize) -> Result<f64> {
    record
        .final_state
        .spheres
        .iter()
        .find(|(i, _)| *i == id)
        .map(|(_, s)| s.position_m.z)
        .ok_or_else(|| Error::Simulation {
            time_s: scenario.run.steps as f64 * scenario.run.dt_s,
            message: format!("sphere {id} of the stack left the domain"),
            fix: "see validate::contact::mfix::stack_test".into(),
        })
}

/// MFiX-DEM's stacked particles: a sphere of r = 5 mm on the floor, one of
/// 3 mm on it, settled by the damping (e = 0.5, frictionless). Under
/// gravity, dropped from touching: the floor carries both weights, the
/// lower sphere the upper's, and each overlap is Hertz's under its load.
/// Between the floor and a ceiling 30 µm lower than the stack is tall,
/// without gravity: the three contacts carry one force F, whose Hertz
/// overlaps δ_k = (3 F / (4 E* √R*_k))^(2/3) add up to the 30 µm.
pub(super) fn stack_test(gate: &mut Gate, engine: &Runner) -> Result<()> {
    let (r1, r2, youngs) = (0.005, 0.003, 5e6);
    let (m1, m2) = (mass_kg(r1), mass_kg(r2));
    let e_star = effective_modulus(youngs);
    let r12 = r1 * r2 / (r1 + r2);
    let stack = |gravity: bool, ceiling_m: Option<f64>, spheres| Setup {
        name: "mfix-stack",
        gravity,
        ceiling_m,
        youngs_modulus_pa: youngs,
        restitution: 0.5,
        friction: 0.0,
        spheres,
        dt_s: 1e-5,
        // The upper contact rings at about 1.5 kHz with a damping ratio
        // of 0.2: after 0.2 s its amplitude is e^(−60) of the start.
        duration_s: 0.2,
        sample_interval_s: 1e-3,
        tangential: "liggghts",
    };
    let hertz = "Hertz under the weight carried";
    let on_the_floor = stack(true, None, vec![(r1, r1, 0.0), (2.0 * r1 + r2, r2, 0.0)]);
    let Some((scenario, record)) = on_the_floor.run(engine)? else {
        return Ok(());
    };
    let (z1, z2) = (
        final_z_m(&scenario, &record, 0)?,
        final_z_m(&scenario, &record, 1)?,
    );
    gate.value(
        "mfix-stack",
        ("stack_overlap", "floor–lower sphere overlap (m)"),
        "liggghts",
        r1 - z1,
        hertz_overlap_m((m1 + m2) * G, e_star, r1),
        hertz,
    )?;
    gate.value(
        "mfix-stack",
        ("stack_overlap", "lower–upper sphere overlap (m)"),
        "liggghts",
        r1 + r2 - (z2 - z1),
        hertz_overlap_m(m2 * G, e_star, r12),
        hertz,
    )?;
    // Between walls: each δ_k ∝ F^(2/3), so F follows from their sum.
    let squeeze = 30e-6;
    let height = 2.0 * (r1 + r2) - squeeze;
    let per_force: f64 = [r1, r12, r2]
        .iter()
        .map(|&r| (3.0 / (4.0 * e_star * r.sqrt())).powf(2.0 / 3.0))
        .sum();
    let force = (squeeze / per_force).powf(1.5);
    let between = stack(
        false,
        Some(height),
        vec![
            (r1 - squeeze / 3.0, r1, 0.0),
            (2.0 * r1 + r2 - 2.0 * squeeze / 3.0, r2, 0.0),
        ],
    );
    let Some((scenario, record)) = between.run(engine)? else {
        return Ok(());
    };
    let (z1, z2) = (
        final_z_m(&scenario, &record, 0)?,
        final_z_m(&scenario, &record, 1)?,
    );
    let squeezed = "Hertz, one force through the stack";
    for (label, overlap, r_star) in [
        ("between walls: floor–lower overlap (m)", r1 - z1, r1),
        (
            "between walls: lower–upper overlap (m)",
            r1 + r2 - (z2 - z1),
            r12,
        ),
        (
            "between walls: upper–ceiling overlap (m)",
            z2 + r2 - height,
            r2,
        ),
    ] {
        gate.value(
            "mfix-stack",
            ("stack_overlap", label),
            "liggghts",
            overlap,
            hertz_overlap_m(force, e_star, r_star),
            squeezed,
        )?;
    }
    Ok(())
}

/// The least-squares slope of y against t.
fn slope(points: &[(f64, f64)]) -> f64 {
    let n = points.len() as f64;
    let (mt, my) = points
        .iter()
        .fold((0.0, 0.0), |(a, b), p| (a + p.0 / n, b + p.1 / n));
    let (num, den) = points.iter().fold((0.0, 0.0), |(a, b), p| {
        (a + (p.0 - mt) * (p.1 - my), b + (p.0 - mt).powi(2))
    });
    num / den
}

/// MFiX-DEM's sliding-then-rolling sphere: r = 2 mm resting on the floor
/// at its Hertz overlap, thrown at v0 = 0.1 m/s without spin (μ = 0.5,
/// e = 0.5). While it slides, friction μ m g slows it at μ g and spins it
/// up, so the slip v − ω r falls at 7/2 μ g and ends at t* = 2 v0 /
/// (7 μ g); then it rolls at 5/7 v0 (its angular momentum about the
/// contact point is kept). The soft tangential spring rings at about
/// 2π √(m / k_t) = 3 ms on top of that: the rows read fits and averages.
pub(super) fn slide_to_roll_test(gate: &mut Gate, engine: &Runner) -> Result<()> {
    let (r, youngs, mu, v0) = (0.002, 5e6, 0.5, 0.1);
    let m = mass_kg(r);
    let overlap = hertz_overlap_m(m * G, effective_modulus(youngs), r);
    let t_star = 2.0 * v0 / (7.0 * mu * G);
    let case = "mfix-slide-to-roll";
    for &law in engine.laws() {
        let setup = Setup {
            name: "mfix-slide-to-roll",
            gravity: true,
            ceiling_m: None,
            youngs_modulus_pa: youngs,
            restitution: 0.5,
            friction: mu,
            spheres: vec![(r - overlap, r, v0)],
            dt_s: 1e-5,
            duration_s: 0.02,
            sample_interval_s: 1e-4,
            tangential: law,
        };
        let Some((_, record)) = setup.run(engine)? else {
            return Ok(());
        };
        // (t, v_x, ω_y r) at every sample.
        let motion: Vec<(f64, f64, f64)> = record
            .trajectories
            .iter()
            .map(|p| {
                let s = &p.sphere;
                (p.t_s, s.velocity_m_s.x, s.angular_velocity_rad_s.y * r)
            })
            .collect();
        let sliding: Vec<_> = motion
            .iter()
            .filter(|p| p.0 > 0.1 * t_star && p.0 < 0.9 * t_star)
            .collect();
        let deceleration = -slope(&sliding.iter().map(|p| (p.0, p.1)).collect::<Vec<_>>());
        let slip: Vec<(f64, f64)> = sliding.iter().map(|p| (p.0, p.1 - p.2)).collect();
        let slip_rate = slope(&slip);
        let n = slip.len() as f64;
        let (mt, mu_slip) = slip
            .iter()
            .fold((0.0, 0.0), |(a, b), p| (a + p.0 / n, b + p.1 / n));
        // Where the fitted slip line reaches zero.
        let stick = mt - mu_slip / slip_rate;
        let rolling: Vec<f64> = motion.iter().filter(|p| p.0 > 0.015).map(|p| p.1).collect();
        let v_end = rolling.iter().sum::<f64>() / rolling.len() as f64;
        let theory = "rigid sphere, Coulomb friction";
        gate.value(
            case,
            ("slide_deceleration", "deceleration while sliding (m/s²)"),
            law,
            deceleration,
            mu * G,
            theory,
        )?;
        gate.value(
            case,
            ("slide_to_roll_time", "time the slip ends, t* (s)"),
            law,
            stick,
            t_star,
            theory,
        )?;
        gate.value(
            case,
            ("roll_speed", "rolling speed (m/s)"),
            law,
            v_end,
            5.0 / 7.0 * v0,
            theory,
        )?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hertz_overlap_inverts_the_hertz_force() {
        let (e_star, r_star) = (2.7e6, 3e-3);
        let delta = hertz_overlap_m(0.02, e_star, r_star);
        let force = 4.0 / 3.0 * e_star * r_star.sqrt() * delta.powf(1.5);
        assert!((force / 0.02 - 1.0).abs() < 1e-12, "{force}");
    }

    #[test]
    fn a_setup_writes_one_row_per_sphere_and_traces_them_all() {
        let setup = Setup {
            name: "s",
            gravity: true,
            ceiling_m: Some(0.02),
            youngs_modulus_pa: 5e6,
            restitution: 0.5,
            friction: 0.0,
            spheres: vec![(0.005, 0.005, 0.0), (0.013, 0.003, 0.1)],
            dt_s: 1e-5,
            duration_s: 0.01,
            sample_interval_s: 1e-3,
            tangential: "coulomb",
        };
        let (text, csv) = setup.files();
        assert_eq!(csv.lines().count(), 3);
        assert!(csv.contains("\n1,0,0,1.3e-2,3e-3,1e-1,0,0\n"), "{csv}");
        assert!(text.contains("trajectory_ids = [0, 1]"), "{text}");
        assert!(text.contains("tangential = \"coulomb\""), "{text}");
        assert!(
            text.contains("point_m = [0.0, 0.0, 2e-2]\nnormal = [0.0, 0.0, -1.0]"),
            "{text}"
        );
    }
}

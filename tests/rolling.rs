//! The tangential law against rigid-body theory, on the CPU engine and
//! (when there is an adapter) the GPU engine: a sphere on a plane whose
//! friction makes it roll without slipping, slide, or slide and then roll.
//! Theory (a uniform sphere, I = 2/5 m r², Coulomb friction μ):
//! - on an incline of angle θ with tan θ < 7/2 μ it rolls without slipping,
//!   its centre accelerating at a = 5/7 g sin θ; above, it slides at
//!   a = g (sin θ − μ cos θ) while spinning up at α = 5/2 μ g cos θ / r;
//! - thrown along a level plane at v₀ without spin, it slides, slowing at
//!   μ g, until v = ω r at t* = 2 v₀ / (7 μ g); then rolls at 5/7 v₀.
//!
//! The spring of the tangential history makes the contact soft: its
//! oscillations (period about 2π √(m/k_t) ≈ 3 ms here) ride on the rigid
//! motion, and the checks read averages over many of them.

mod common;

use talus::physics::Vec3;
use talus::record::RunRecord;
use talus::scenario::Scenario;

const R: f64 = 0.002;
const RHO: f64 = 2500.0;
const E: f64 = 5.0e6;
const NU: f64 = 0.3;
const MU: f64 = 0.5;
const G: f64 = 9.81;

/// One sphere resting on the plane z = 0 at its Hertz equilibrium overlap
/// under gravity g (tilted for an incline: the plane stays level, gravity
/// turns), thrown at `v0` along x; sampled every 0.1 ms (10 steps).
fn scenario(dir: &std::path::Path, gravity: Vec3, v0: f64, duration_s: f64) -> Scenario {
    let mass = RHO * 4.0 / 3.0 * std::f64::consts::PI * R.powi(3);
    let e_star = E / (2.0 * (1.0 - NU * NU));
    let load = mass * -gravity.z;
    let overlap = (load / (4.0 / 3.0 * e_star * R.sqrt())).powf(2.0 / 3.0);
    std::fs::write(
        dir.join("spheres.csv"),
        format!(
            "id,x_m,y_m,z_m,r_m,vx_m_s,vy_m_s,vz_m_s\n0,0.0,0.0,{},{R},{v0},0.0,0.0\n",
            R - overlap
        ),
    )
    .unwrap();
    let text = format!(
        r#"name = "rolling"
gravity_m_s2 = [{}, {}, {}]
[domain]
min_m = [-0.05, -0.01, -0.005]
max_m = [0.15, 0.01, 0.02]
[materials.standard]
density_kg_m3 = {RHO}
youngs_modulus_pa = {E}
poisson_ratio = {NU}
restitution = 0.5
friction = {MU}
[particles]
material = "standard"
file = "spheres.csv"
[[walls]]
name = "plane"
[walls.shape]
kind = "plane"
point_m = [0.0, 0.0, 0.0]
normal = [0.0, 0.0, 1.0]
[run]
dt_s = 1.0e-5
duration_s = {duration_s}
[run.model]
kind = "hertz-mindlin"
[output]
sample_interval_s = 1.0e-4
trajectory_ids = [0]
"#,
        gravity.x, gravity.y, gravity.z
    );
    let path = dir.join("rolling.toml");
    std::fs::write(&path, text).unwrap();
    common::load(&path)
}

fn on_every_engine(s: &Scenario) -> Vec<(&'static str, RunRecord)> {
    let mut runs = vec![("cpu", common::run_cpu(s))];
    if let Some(record) = common::run_gpu(s) {
        runs.push(("gpu", record));
    }
    runs
}

/// (t, x, v_x, ω_y r) of the sphere at every sample.
fn motion(record: &RunRecord) -> Vec<(f64, f64, f64, f64)> {
    record
        .trajectories
        .iter()
        .map(|p| {
            let s = &p.sphere;
            (
                p.t_s,
                s.position_m.x,
                s.velocity_m_s.x,
                s.angular_velocity_rad_s.y * s.radius_m,
            )
        })
        .collect()
}

/// The least-squares line y = slope · t + intercept through (t, y).
fn line_fit(points: impl Iterator<Item = (f64, f64)> + Clone) -> (f64, f64) {
    let n = points.clone().count() as f64;
    let (st, sy) = points
        .clone()
        .fold((0.0, 0.0), |(a, b), p| (a + p.0, b + p.1));
    let (mt, my) = (st / n, sy / n);
    let (num, den) = points.fold((0.0, 0.0), |(a, b), p| {
        (a + (p.0 - mt) * (p.1 - my), b + (p.0 - mt).powi(2))
    });
    let slope = num / den;
    (slope, my - slope * mt)
}

/// The acceleration: the slope of v_x(t) over the samples.
fn fitted_acceleration(m: &[(f64, f64, f64, f64)]) -> f64 {
    line_fit(m.iter().map(|p| (p.0, p.2))).0
}

fn incline(theta_deg: f64) -> Vec3 {
    let t = theta_deg.to_radians();
    Vec3::new(G * t.sin(), 0.0, -G * t.cos())
}

#[test]
fn a_sphere_on_a_gentle_incline_rolls_without_slipping_at_five_sevenths_g_sin_theta() {
    // tan 20° = 0.36 < 7/2 μ = 1.75.
    let dir = tempfile::tempdir().unwrap();
    let theta = 20.0f64;
    let s = scenario(dir.path(), incline(theta), 0.0, 0.03);
    let expected = 5.0 / 7.0 * G * theta.to_radians().sin();
    for (engine, record) in on_every_engine(&s) {
        let m = motion(&record);
        // After the first 5 ms (the contact's spring settling).
        let late: Vec<_> = m.iter().copied().filter(|p| p.0 >= 0.005).collect();
        let a = fitted_acceleration(&late);
        eprintln!("{engine}: a = {a:.4} m/s², theory 5/7 g sin θ = {expected:.4}");
        assert!(
            (a / expected - 1.0).abs() < 0.01,
            "{engine}: a = {a} against {expected} (sliding would give {})",
            G * (theta.to_radians().sin() - MU * theta.to_radians().cos())
        );
        // Rolling: the contact point is at rest, v = ω r, to 1 % of v.
        let &(_, _, v, w_r) = m.last().unwrap();
        assert!(
            (v - w_r).abs() < 0.01 * v.abs(),
            "{engine}: v {v}, ω r {w_r}"
        );
    }
}

#[test]
fn a_sphere_on_a_steep_incline_slides_at_g_sin_minus_mu_cos() {
    // tan 70° = 2.75 > 7/2 μ: sliding, friction at its Coulomb bound.
    let dir = tempfile::tempdir().unwrap();
    let theta = 70.0f64.to_radians();
    let s = scenario(dir.path(), incline(70.0), 0.0, 0.03);
    let expected = G * (theta.sin() - MU * theta.cos());
    let spin_up = 2.5 * MU * G * theta.cos();
    for (engine, record) in on_every_engine(&s) {
        let m = motion(&record);
        let late: Vec<_> = m.iter().copied().filter(|p| p.0 >= 0.005).collect();
        let a = fitted_acceleration(&late);
        // ω r grows at α r = 5/2 μ g cos θ.
        let alpha_r = line_fit(late.iter().map(|p| (p.0, p.3))).0;
        eprintln!(
            "{engine}: a = {a:.4} m/s² (theory {expected:.4}), α r = {alpha_r:.4} (theory {spin_up:.4})"
        );
        assert!(
            (a / expected - 1.0).abs() < 0.01,
            "{engine}: a = {a} against {expected}"
        );
        assert!(
            (alpha_r / spin_up - 1.0).abs() < 0.01,
            "{engine}: α r = {alpha_r} against {spin_up}"
        );
    }
}

#[test]
fn a_sphere_thrown_without_spin_slides_then_rolls_at_five_sevenths_of_its_speed() {
    let dir = tempfile::tempdir().unwrap();
    let v0 = 0.1;
    let s = scenario(dir.path(), Vec3::new(0.0, 0.0, -G), v0, 0.02);
    let t_star = 2.0 * v0 / (7.0 * MU * G);
    let runs = on_every_engine(&s);
    for (engine, record) in &runs {
        let m = motion(record);
        // Sliding: v falls at μ g until t*.
        let sliding: Vec<_> = m
            .iter()
            .copied()
            .filter(|p| p.0 > 0.1 * t_star && p.0 < 0.9 * t_star)
            .collect();
        let a = fitted_acceleration(&sliding);
        // Rolling after t*, at 5/7 v₀, averaged over the last 5 ms.
        let rolling: Vec<f64> = m.iter().filter(|p| p.0 > 0.015).map(|p| p.2).collect();
        let v_end = rolling.iter().sum::<f64>() / rolling.len() as f64;
        // The slip speed u = v − ω r falls at 7/2 μ g while sliding: where
        // its fitted line reaches 0 is when the slip ends, t*.
        let (du, u0) = line_fit(sliding.iter().map(|p| (p.0, p.2 - p.3)));
        let stick = -u0 / du;
        // And after it the sphere rolls: no slip beyond 1 % of v₀.
        let slipping_late = m
            .iter()
            .filter(|p| p.0 > t_star + 0.002)
            .map(|p| (p.2 - p.3).abs())
            .fold(0.0, f64::max);
        eprintln!(
            "{engine}: sliding a = {a:.4} (theory −μg = {:.4}), slip falls at {du:.4} (theory −7/2 μg = {:.4}) and ends at {stick:.5} s (theory {t_star:.5}), then rolls at {v_end:.5} (theory {:.5}, slip below {slipping_late:.1e})",
            -MU * G,
            -3.5 * MU * G,
            5.0 / 7.0 * v0
        );
        assert!((a / (-MU * G) - 1.0).abs() < 0.01, "{engine}: a = {a}");
        assert!(
            (du / (-3.5 * MU * G) - 1.0).abs() < 0.01,
            "{engine}: du/dt = {du}"
        );
        assert!(
            (v_end / (5.0 / 7.0 * v0) - 1.0).abs() < 0.005,
            "{engine}: v = {v_end}"
        );
        // 4 % early, not 1 %: LIGGGHTS' law (the default, for parity) adds
        // its tangential damping γ_t u beyond the Coulomb cap while the
        // spring is still short, so at first touch the friction impulse is
        // 3.4 times μ m g over the first 0.1 ms (v 0.09835 and ω r 0.00411 at
        // 0.1 ms against 0.09951 and 0.00123), and the slip ends at 5.59 ms
        // against 5.82. Issue 26's law that keeps Coulomb's bound must bring
        // it within 1 %. A 10 % change of μ still moves t* by 10 %.
        assert!(
            (stick / t_star - 1.0).abs() < 0.05,
            "{engine}: slip ends at {stick}"
        );
        assert!(
            slipping_late < 0.01 * v0,
            "{engine}: still slipping at {slipping_late}"
        );
    }
    // The two engines sample by sample, through the capped phase and the
    // sticking that follows it (a spring the GPU did not cap in its history
    // would keep the friction at μ m g after t*).
    if let [(_, cpu), (_, gpu)] = &runs[..] {
        let (cpu, gpu) = (motion(cpu), motion(gpu));
        assert_eq!(cpu.len(), gpu.len());
        let worst = cpu
            .iter()
            .zip(&gpu)
            .map(|(c, g)| (c.2 - g.2).abs().max((c.3 - g.3).abs()))
            .fold(0.0, f64::max);
        eprintln!("cpu and gpu differ by at most {worst:.2e} m/s in v and ω r");
        // 2.6e-6 m/s measured (f32 against f64 over 2000 steps); the
        // uncapped history gives 5.7e-3 by the end.
        assert!(worst < 2e-4 * v0, "cpu and gpu differ by {worst} m/s");
    }
}

//! Clouds generated from a scenario's `[particles]` table, checked against
//! the distribution they declare: a truncated lognormal (Kolmogorov–
//! Smirnov against its CDF, integrated here by Simpson's rule rather than
//! with the erf the sampler uses), discrete radii weighted by count and by
//! mass (binomial fractions), and random sequential addition keeping
//! `min_gap_m` between every pair (all pairs, brute force).

mod common;

use talus::scenario::Scenario;

/// A 0.12 m cube region in a domain without walls; `distribution` is the
/// inline table of `particles.distribution`.
fn cloud(count: usize, distribution: &str, min_gap_m: f64) -> Scenario {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("cloud.toml");
    std::fs::write(
        &path,
        format!(
            r#"name = "cloud"
gravity_m_s2 = [0.0, 0.0, -9.81]
[domain]
min_m = [-0.07, -0.07, -0.07]
max_m = [0.07, 0.07, 0.07]
{material}[particles]
material = "standard"
count = {count}
seed = 11
distribution = {distribution}
[particles.insertion]
region_min_m = [-0.06, -0.06, -0.06]
region_max_m = [0.06, 0.06, 0.06]
min_gap_m = {min_gap_m}
[run]
dt_s = 1.0e-5
duration_s = 1.0e-4
[run.model]
kind = "hertz-mindlin"
[output]
sample_interval_s = 1.0e-4
"#,
            material = common::standard_material(0.5, 0.5)
        ),
    )
    .unwrap();
    common::load(&path)
}

fn radii(s: &Scenario) -> Vec<f64> {
    s.spheres.iter().map(|p| p.radius_m).collect()
}

/// ∫ₐᵇ f by Simpson's rule on 2000 intervals.
fn simpson(f: impl Fn(f64) -> f64, a: f64, b: f64) -> f64 {
    let n = 2000;
    let h = (b - a) / n as f64;
    let inner: f64 = (1..n)
        .map(|i| f(a + i as f64 * h) * if i % 2 == 1 { 4.0 } else { 2.0 })
        .sum();
    (f(a) + f(b) + inner) * h / 3.0
}

#[test]
fn a_truncated_lognormal_cloud_follows_its_cdf() {
    let (median, sigma, min, max): (f64, f64, f64, f64) = (0.002, 0.25, 0.0014, 0.003);
    let s = cloud(
        3000,
        &format!(
            r#"{{ kind = "lognormal", median_m = {median}, sigma = {sigma}, min_m = {min}, max_m = {max} }}"#
        ),
        0.0,
    );
    let mut r = radii(&s);
    assert_eq!(r.len(), 3000);
    assert!(
        r.iter().all(|&x| (min..=max).contains(&x)),
        "a radius outside [min, max]"
    );
    r.sort_by(f64::total_cmp);
    // The density of ln r is normal; the truncated CDF in r.
    let pdf = |x: f64| {
        let z = (x.ln() - median.ln()) / sigma;
        (-0.5 * z * z).exp() / (x * sigma * (2.0 * std::f64::consts::PI).sqrt())
    };
    let mass = simpson(pdf, min, max);
    let cdf = |x: f64| simpson(pdf, min, x) / mass;
    let n = r.len() as f64;
    let d = r
        .iter()
        .enumerate()
        .map(|(i, &x)| {
            let f = cdf(x);
            (f - i as f64 / n).abs().max((f - (i + 1) as f64 / n).abs())
        })
        .fold(0.0, f64::max);
    // Kolmogorov's critical value at α = 0.001 is 1.95/√n = 0.036. The
    // limiting D of a sampler that ignored the truncation (renormalizing
    // nothing) is 0.077, of a median 5 % off 0.061; σ 0.30 for 0.25 gives
    // only 0.024, which the truncation to [1.4, 3] mm hides at this n.
    eprintln!("lognormal: D = {d:.4} (critical {:.4})", 1.95 / n.sqrt());
    assert!(d < 1.95 / n.sqrt(), "Kolmogorov–Smirnov D = {d}");
}

/// The fraction of spheres of radius `r`.
fn fraction_of(radii: &[f64], r: f64) -> f64 {
    radii.iter().filter(|&&x| (x - r).abs() < 1e-12).count() as f64 / radii.len() as f64
}

#[test]
fn discrete_radii_weighted_by_count_and_by_mass_have_their_number_fractions() {
    let n = 2000;
    let (small, large): (f64, f64) = (0.0015, 0.0025);
    let by_count = radii(&cloud(
        n,
        &format!(
            r#"{{ kind = "discrete", radii_m = [{small}, {large}], weights = [1.0, 3.0], by = "count" }}"#
        ),
        0.0,
    ));
    // Equal masses: numbers in the ratio 1/r³.
    let by_mass = radii(&cloud(
        n,
        &format!(
            r#"{{ kind = "discrete", radii_m = [{small}, {large}], weights = [1.0, 1.0], by = "mass" }}"#
        ),
        0.0,
    ));
    let mass_expected = large.powi(-3) / (small.powi(-3) + large.powi(-3));
    for (what, radii, expected) in [
        ("by count", &by_count, 0.75),
        ("by mass", &by_mass, mass_expected),
    ] {
        assert!(
            radii.iter().all(|&r| r == small || r == large),
            "{what}: a radius that is not listed"
        );
        let f = fraction_of(radii, large);
        let se = (expected * (1.0 - expected) / n as f64).sqrt();
        eprintln!("{what}: {f:.4} of the spheres are large, expected {expected:.4} ± {se:.4}");
        // 4 SE (0.04 and 0.034); reading count weights as mass weights or
        // the reverse moves the fraction by more than 0.3.
        assert!(
            (f - expected).abs() < 4.0 * se,
            "{what}: fraction {f} against {expected}"
        );
    }
}

#[test]
fn random_sequential_addition_keeps_min_gap_between_every_pair() {
    let gap = 0.0005;
    let s = cloud(
        2000,
        r#"{ kind = "uniform", min_m = 0.0015, max_m = 0.0025 }"#,
        gap,
    );
    let spheres = &s.spheres;
    let mut closest = f64::INFINITY;
    for (i, a) in spheres.iter().enumerate() {
        // Whole spheres inside the region.
        for k in 0..3 {
            assert!(
                a.position_m[k] - a.radius_m >= -0.06 && a.position_m[k] + a.radius_m <= 0.06,
                "sphere {i} reaches out of the region"
            );
        }
        for b in &spheres[i + 1..] {
            let surface_gap = (a.position_m - b.position_m).norm() - a.radius_m - b.radius_m;
            closest = closest.min(surface_gap);
        }
    }
    eprintln!("closest surfaces {closest:.3e} m apart, min_gap_m {gap}");
    assert!(
        closest >= gap * (1.0 - 1e-12),
        "two spheres {closest} m apart"
    );
    // The rule binds: at this fill (about 4 %, with the gap's shell 7 %)
    // some pair sits within 20 % of the gap.
    assert!(
        closest < 1.2 * gap,
        "closest pair {closest} m apart: the gap never bound"
    );
}

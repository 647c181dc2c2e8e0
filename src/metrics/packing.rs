//! Packing fraction: the solid volume inside a sampling box, from the exact
//! volume of each sphere–box intersection (not by counting centres).
//!
//! The cross-section of a sphere at height z is a disk; its area inside the
//! box's rectangle has a closed form (integrals of √(ρ² − x²)). The volume is
//! the integral of that area over z, done by Gauss–Legendre quadrature on
//! the pieces between the heights where the disk starts or stops touching an
//! edge or corner of the rectangle, where the area is smooth, so the
//! quadrature converges to round-off.

use crate::physics::Vec3;

/// ∫ √(ρ² − x²) dx.
fn semicircle_antiderivative(x: f64, rho: f64) -> f64 {
    let x = x.clamp(-rho, rho);
    0.5 * (x * (rho * rho - x * x).max(0.0).sqrt() + rho * rho * (x / rho).asin())
}

/// Area of the disk of radius `rho` centred at the origin inside the
/// rectangle [x0, x1] × [y0, y1].
pub fn disk_rectangle_area(rho: f64, x0: f64, x1: f64, y0: f64, y1: f64) -> f64 {
    if rho <= 0.0 {
        return 0.0;
    }
    let (a, b) = (x0.max(-rho), x1.min(rho));
    if a >= b || y0 >= y1 {
        return 0.0;
    }
    // Split [a, b] where the circle crosses y = y0 or y = y1; on each piece
    // the upper bound is y1 or the circle, the lower bound y0 or the circle.
    let mut cuts = vec![a, b];
    for y in [y0, y1] {
        if y.abs() < rho {
            let x = (rho * rho - y * y).sqrt();
            cuts.extend([-x, x].into_iter().filter(|&c| c > a && c < b));
        }
    }
    cuts.sort_by(f64::total_cmp);
    let mut area = 0.0;
    for w in cuts.windows(2) {
        let (l, r) = (w[0], w[1]);
        let mid = 0.5 * (l + r);
        let h = (rho * rho - mid * mid).sqrt();
        let arc = semicircle_antiderivative(r, rho) - semicircle_antiderivative(l, rho);
        let upper = if y1 < h { y1 * (r - l) } else { arc };
        let lower = if y0 > -h { y0 * (r - l) } else { -arc };
        let top = if y1 < h { y1 } else { h };
        let bottom = if y0 > -h { y0 } else { -h };
        if top > bottom {
            area += upper - lower;
        }
    }
    area
}

/// 20-point Gauss–Legendre nodes and weights on [−1, 1] (positive half).
const GAUSS_NODES: [f64; 10] = [
    0.076_526_521_133_497_33,
    0.227_785_851_141_645_08,
    0.373_706_088_715_419_56,
    0.510_867_001_950_827_1,
    0.636_053_680_726_515,
    0.746_331_906_460_150_8,
    0.839_116_971_822_218_8,
    0.912_234_428_251_326,
    0.963_971_927_277_913_8,
    0.993_128_599_185_094_9,
];
const GAUSS_WEIGHTS: [f64; 10] = [
    0.152_753_387_130_725_85,
    0.149_172_986_472_603_75,
    0.142_096_109_318_382_05,
    0.131_688_638_449_176_63,
    0.118_194_531_961_518_42,
    0.101_930_119_817_240_44,
    0.083_276_741_576_704_75,
    0.062_672_048_334_109_06,
    0.040_601_429_800_386_94,
    0.017_614_007_139_152_12,
];

/// Volume of the sphere (centre `c`, radius `r`) inside the box [lo, hi].
pub fn sphere_box_volume(c: &Vec3, r: f64, lo: &Vec3, hi: &Vec3) -> f64 {
    let (x0, x1) = (lo.x - c.x, hi.x - c.x);
    let (y0, y1) = (lo.y - c.y, hi.y - c.y);
    let (z0, z1) = ((lo.z - c.z).max(-r), (hi.z - c.z).min(r));
    if z0 >= z1 || x0 >= r || x1 <= -r || y0 >= r || y1 <= -r {
        return 0.0;
    }
    if x0 <= -r && x1 >= r && y0 <= -r && y1 >= r && z0 <= -r && z1 >= r {
        return 4.0 / 3.0 * std::f64::consts::PI * r * r * r;
    }
    // Heights where the cross-section radius equals the distance to an edge
    // line or a corner: the area's derivative jumps there.
    let mut cuts = vec![z0, z1];
    let xs = [x0, x1];
    let ys = [y0, y1];
    let mut distances: Vec<f64> = xs.iter().chain(&ys).map(|d| d.abs()).collect();
    for x in xs {
        for y in ys {
            distances.push(x.hypot(y));
        }
    }
    for d in distances {
        if d < r {
            let z = (r * r - d * d).sqrt();
            cuts.extend([-z, z].into_iter().filter(|&h| h > z0 && h < z1));
        }
    }
    cuts.sort_by(f64::total_cmp);
    let area = |z: f64| disk_rectangle_area((r * r - z * z).max(0.0).sqrt(), x0, x1, y0, y1);
    let mut volume = 0.0;
    for w in cuts.windows(2) {
        let (mid, half) = (0.5 * (w[0] + w[1]), 0.5 * (w[1] - w[0]));
        for (t, weight) in GAUSS_NODES.iter().zip(GAUSS_WEIGHTS) {
            volume += weight * half * (area(mid - half * t) + area(mid + half * t));
        }
    }
    volume
}

/// Solid volume fraction inside the box [lo, hi].
pub fn packing_fraction<'a>(
    spheres: impl IntoIterator<Item = (&'a Vec3, f64)>,
    lo: &Vec3,
    hi: &Vec3,
) -> f64 {
    let solid: f64 = spheres
        .into_iter()
        .map(|(c, r)| sphere_box_volume(c, r, lo, hi))
        .sum();
    let box_volume = (hi.x - lo.x) * (hi.y - lo.y) * (hi.z - lo.z);
    solid / box_volume
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn relative(a: f64, b: f64) -> f64 {
        (a - b).abs() / b
    }

    #[test]
    fn disk_areas_in_simple_rectangles() {
        let full = disk_rectangle_area(1.0, -2.0, 2.0, -2.0, 2.0);
        assert!(relative(full, PI) < 1e-14);
        let half = disk_rectangle_area(1.0, 0.0, 2.0, -2.0, 2.0);
        assert!(relative(half, PI / 2.0) < 1e-14);
        let quarter = disk_rectangle_area(1.0, 0.0, 2.0, 0.0, 2.0);
        assert!(relative(quarter, PI / 4.0) < 1e-14);
        // The strip |y| <= 0.5: the disk less two segments of height 0.5,
        // each π/3 − √3/4.
        let strip = disk_rectangle_area(1.0, -2.0, 2.0, -0.5, 0.5);
        assert!(relative(strip, PI - 2.0 * (PI / 3.0 - 3f64.sqrt() / 4.0)) < 1e-14);
    }

    #[test]
    fn sphere_volumes_cut_by_planes() {
        let c = Vec3::zeros();
        let big = 10.0;
        let v = |lo: [f64; 3], hi: [f64; 3]| {
            sphere_box_volume(&c, 1.0, &Vec3::from(lo), &Vec3::from(hi))
        };
        let ball = 4.0 / 3.0 * PI;
        assert!(relative(v([-big; 3], [big; 3]), ball) < 1e-14);
        assert!(relative(v([-big, -big, 0.0], [big; 3]), ball / 2.0) < 1e-12);
        assert!(relative(v([0.0, 0.0, 0.0], [big; 3]), ball / 8.0) < 1e-12);
        // Cap of height h = 0.5: π h² (3r − h)/3.
        let cap = PI * 0.25 * 2.5 / 3.0;
        assert!(relative(v([-big, -big, 0.5], [big; 3]), cap) < 1e-12);
        // Cube of edge 1 centred in the ball of radius 1: whole cube inside.
        assert!(relative(v([-0.5; 3], [0.5; 3]), 1.0) < 1e-12);
    }

    #[test]
    fn sphere_box_volume_agrees_with_monte_carlo() {
        let mut rng = crate::scenario::distribution::SeededRng::new(8);
        let c = Vec3::new(0.3, -0.2, 0.1);
        let (lo, hi) = (Vec3::new(0.0, -0.9, -0.4), Vec3::new(2.0, 0.35, 0.6));
        let exact = sphere_box_volume(&c, 1.0, &lo, &hi);
        let n = 2_000_000;
        let mut inside = 0;
        for _ in 0..n {
            let p = Vec3::new(
                rng.uniform_in(-1.0, 1.0),
                rng.uniform_in(-1.0, 1.0),
                rng.uniform_in(-1.0, 1.0),
            );
            let x = c + p;
            if p.norm_squared() <= 1.0 && (0..3).all(|a| x[a] >= lo[a] && x[a] <= hi[a]) {
                inside += 1;
            }
        }
        let estimate = 8.0 * inside as f64 / n as f64;
        // Binomial standard error of the estimate, about 1.3e-3 here.
        let p = inside as f64 / n as f64;
        let sigma = 8.0 * (p * (1.0 - p) / n as f64).sqrt();
        assert!(
            (estimate - exact).abs() < 4.0 * sigma,
            "exact {exact}, Monte Carlo {estimate} ± {sigma}"
        );
    }
}

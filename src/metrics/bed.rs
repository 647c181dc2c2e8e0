//! Statistics of a granular bed from one snapshot: packing fraction in a
//! sampling box and its profile in z, coordination number, and overlaps.

use super::contacts::Contacts;
use super::packing::{packing_fraction, sphere_box_volume};
use crate::physics::sphere::Sphere;
use crate::physics::Vec3;

/// Mean, median, 95th percentile and maximum of a sample (all 0 if empty).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Distribution {
    pub count: usize,
    pub mean: f64,
    pub median: f64,
    pub p95: f64,
    pub max: f64,
}

impl Distribution {
    pub fn of(mut values: Vec<f64>) -> Distribution {
        if values.is_empty() {
            return Distribution::default();
        }
        values.sort_by(f64::total_cmp);
        let n = values.len();
        // Nearest-rank percentiles: a value that occurs in the sample.
        let rank = |q: f64| values[((q * n as f64).ceil() as usize).clamp(1, n) - 1];
        Distribution {
            count: n,
            mean: values.iter().sum::<f64>() / n as f64,
            median: rank(0.5),
            p95: rank(0.95),
            max: values[n - 1],
        }
    }
}

/// The height of a bed's free surface: the mean of z + r over the highest
/// 5 % of the spheres by their top (at least one). A looser bed (more
/// friction) stands higher; unlike φ in a central box it sees the whole bed,
/// the layers at the walls included. `None` for no sphere.
pub fn free_surface_m(spheres: &[Sphere]) -> Option<f64> {
    if spheres.is_empty() {
        return None;
    }
    let mut tops: Vec<f64> = spheres
        .iter()
        .map(|s| s.position_m.z + s.radius_m)
        .collect();
    tops.sort_by(|a, b| b.total_cmp(a));
    let n = (spheres.len() / 20).max(1);
    Some(tops[..n].iter().sum::<f64>() / n as f64)
}

/// A box the statistics of the bulk are taken in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SamplingBox {
    pub min_m: Vec3,
    pub max_m: Vec3,
}

impl SamplingBox {
    pub fn contains(&self, x: &Vec3) -> bool {
        (0..3).all(|a| x[a] >= self.min_m[a] && x[a] <= self.max_m[a])
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct BedStatistics {
    /// Solid fraction in the sampling box (exact sphere–box volumes).
    pub packing_fraction: f64,
    /// (slab centre z, solid fraction) over the sampling box's x–y extent.
    pub profile: Vec<(f64, f64)>,
    /// Spheres whose centre is in the sampling box.
    pub central_count: usize,
    /// Mean sphere–sphere contacts per sphere, all spheres.
    pub coordination_all: f64,
    /// The same for spheres whose centre is in the sampling box.
    pub coordination_central: f64,
    /// Central spheres without rattlers (spheres with < 2 contacts).
    pub coordination_central_no_rattlers: f64,
    pub rattler_fraction_central: f64,
    /// δ/R* of sphere–sphere contacts.
    pub overlap_rel: Distribution,
    /// δ/⟨r⟩ of sphere–sphere contacts (⟨r⟩: mean radius of the bed).
    pub overlap_mean_radius_rel: Distribution,
    /// δ/r of sphere–wall contacts.
    pub wall_overlap_rel: Distribution,
}

/// `slab_m`: thickness of the φ(z) slabs, from the box's floor to the top of
/// the bed.
pub fn bed_statistics(
    spheres: &[Sphere],
    contacts: &Contacts,
    sampling: &SamplingBox,
    slab_m: f64,
) -> BedStatistics {
    let n = spheres.len();
    let per_sphere = contacts.per_sphere(n);
    let mean = |v: &[f64]| {
        if v.is_empty() {
            0.0
        } else {
            v.iter().sum::<f64>() / v.len() as f64
        }
    };
    let all: Vec<f64> = per_sphere.iter().map(|&c| c as f64).collect();
    let central: Vec<f64> = (0..n)
        .filter(|&i| sampling.contains(&spheres[i].position_m))
        .map(|i| per_sphere[i] as f64)
        .collect();
    let caged: Vec<f64> = central.iter().copied().filter(|&c| c >= 2.0).collect();
    let mean_radius = mean(&spheres.iter().map(|s| s.radius_m).collect::<Vec<_>>());
    let top = spheres
        .iter()
        .map(|s| s.position_m.z + s.radius_m)
        .fold(sampling.min_m.z, f64::max);
    let mut profile = Vec::new();
    let mut z0 = sampling.min_m.z;
    while slab_m > 0.0 && z0 < top {
        let lo = Vec3::new(sampling.min_m.x, sampling.min_m.y, z0);
        let hi = Vec3::new(sampling.max_m.x, sampling.max_m.y, z0 + slab_m);
        let solid: f64 = spheres
            .iter()
            .map(|s| sphere_box_volume(&s.position_m, s.radius_m, &lo, &hi))
            .sum();
        let volume = (hi.x - lo.x) * (hi.y - lo.y) * slab_m;
        profile.push((z0 + 0.5 * slab_m, solid / volume));
        z0 += slab_m;
    }
    BedStatistics {
        packing_fraction: packing_fraction(
            spheres.iter().map(|s| (&s.position_m, s.radius_m)),
            &sampling.min_m,
            &sampling.max_m,
        ),
        profile,
        central_count: central.len(),
        coordination_all: mean(&all),
        coordination_central: mean(&central),
        coordination_central_no_rattlers: mean(&caged),
        rattler_fraction_central: if central.is_empty() {
            0.0
        } else {
            (central.len() - caged.len()) as f64 / central.len() as f64
        },
        overlap_rel: Distribution::of(
            contacts
                .pairs
                .iter()
                .map(|c| c.overlap_m / c.r_eff_m)
                .collect(),
        ),
        overlap_mean_radius_rel: Distribution::of(
            contacts
                .pairs
                .iter()
                .map(|c| c.overlap_m / mean_radius)
                .collect(),
        ),
        wall_overlap_rel: Distribution::of(
            contacts
                .walls
                .iter()
                .map(|c| c.overlap_m / c.r_eff_m)
                .collect(),
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_rank_percentiles() {
        let d = Distribution::of((1..=20).map(f64::from).collect());
        assert_eq!((d.count, d.median, d.p95, d.max), (20, 10.0, 19.0, 20.0));
        assert_eq!(d.mean, 10.5);
        assert_eq!(Distribution::of(vec![]).count, 0);
    }

    #[test]
    fn the_free_surface_is_the_mean_top_of_the_highest_twentieth() {
        // 100 spheres of r = 0.5 at z = 0 .. 99: the top 5 are z = 95 .. 99,
        // tops 95.5 .. 99.5, mean 97.5; in any order.
        let mut spheres: Vec<Sphere> = (0..100)
            .map(|k| Sphere::at_rest(Vec3::new(0.0, 0.0, k as f64), 0.5))
            .collect();
        spheres.reverse();
        assert_eq!(free_surface_m(&spheres), Some(97.5));
        // Fewer than 20 spheres: the highest one.
        assert_eq!(free_surface_m(&spheres[..3]), Some(99.5));
        assert_eq!(free_surface_m(&[]), None);
    }

    #[test]
    fn a_simple_cubic_lattice_has_six_neighbours_inside() {
        // 6 × 6 × 6 spheres of r = 0.5 at unit spacing, compressed by 1 %.
        let mut spheres = Vec::new();
        for i in 0..6 {
            for j in 0..6 {
                for k in 0..6 {
                    let x = Vec3::new(i as f64, j as f64, k as f64) * 0.99;
                    spheres.push(Sphere::at_rest(x, 0.5));
                }
            }
        }
        let contacts = Contacts::find(&spheres, &[]);
        let sampling = SamplingBox {
            min_m: Vec3::repeat(1.5),
            max_m: Vec3::repeat(3.5),
        };
        let bed = bed_statistics(&spheres, &contacts, &sampling, 0.99);
        assert_eq!(bed.coordination_central, 6.0);
        assert_eq!(bed.rattler_fraction_central, 0.0);
        assert!((bed.overlap_rel.max - 0.01 / 0.25).abs() < 1e-9);
        // Simple cubic: φ = π/6 at contact, / 0.99³ compressed.
        let expected = std::f64::consts::PI / 6.0 / 0.99f64.powi(3);
        assert!(
            (bed.packing_fraction - expected).abs() < 0.02,
            "{}",
            bed.packing_fraction
        );
    }
}

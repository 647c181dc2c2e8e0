//! The contacts of a snapshot, found from positions alone, so the same code
//! serves every engine's output (talus, LIGGGHTS, YADE).

use std::collections::HashMap;

use crate::physics::sphere::Sphere;
use crate::physics::walls::WallGeometry;
use crate::physics::Vec3;

/// One sphere–sphere contact (indices into the snapshot's sphere list).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PairContact {
    pub i: usize,
    pub j: usize,
    pub overlap_m: f64,
    /// R* = r_i r_j / (r_i + r_j).
    pub r_eff_m: f64,
}

/// One sphere–wall contact (R* = r).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WallContact {
    pub i: usize,
    pub wall: usize,
    pub overlap_m: f64,
    pub r_eff_m: f64,
}

#[derive(Debug, Clone, Default, PartialEq)]
pub struct Contacts {
    pub pairs: Vec<PairContact>,
    pub walls: Vec<WallContact>,
}

impl Contacts {
    /// Every overlapping pair and sphere–wall overlap of `spheres`; `walls`
    /// are the walls switched on at the snapshot's time.
    pub fn find(spheres: &[Sphere], walls: &[WallGeometry]) -> Contacts {
        let r_max = spheres.iter().map(|s| s.radius_m).fold(0.0, f64::max);
        let cell = (2.0 * r_max).max(f64::MIN_POSITIVE);
        let key = |x: &Vec3| {
            (
                (x.x / cell).floor() as i64,
                (x.y / cell).floor() as i64,
                (x.z / cell).floor() as i64,
            )
        };
        let mut grid: HashMap<(i64, i64, i64), Vec<usize>> = HashMap::new();
        for (i, s) in spheres.iter().enumerate() {
            grid.entry(key(&s.position_m)).or_default().push(i);
        }
        let mut pairs = Vec::new();
        for (i, a) in spheres.iter().enumerate() {
            let (cx, cy, cz) = key(&a.position_m);
            for dx in -1..=1 {
                for dy in -1..=1 {
                    for dz in -1..=1 {
                        let Some(members) = grid.get(&(cx + dx, cy + dy, cz + dz)) else {
                            continue;
                        };
                        for &j in members.iter().filter(|&&j| j > i) {
                            let b = &spheres[j];
                            let overlap_m =
                                a.radius_m + b.radius_m - (a.position_m - b.position_m).norm();
                            if overlap_m > 0.0 {
                                pairs.push(PairContact {
                                    i,
                                    j,
                                    overlap_m,
                                    r_eff_m: a.radius_m * b.radius_m / (a.radius_m + b.radius_m),
                                });
                            }
                        }
                    }
                }
            }
        }
        pairs.sort_by_key(|p| (p.i, p.j));
        let mut wall_contacts = Vec::new();
        for (i, s) in spheres.iter().enumerate() {
            for (wall, w) in walls.iter().enumerate() {
                if let Some(p) = w.proximity(&s.position_m, s.radius_m) {
                    wall_contacts.push(WallContact {
                        i,
                        wall,
                        overlap_m: s.radius_m - p.distance_m,
                        r_eff_m: s.radius_m,
                    });
                }
            }
        }
        Contacts {
            pairs,
            walls: wall_contacts,
        }
    }

    /// Sphere–sphere contacts of each sphere.
    pub fn per_sphere(&self, n: usize) -> Vec<u32> {
        let mut count = vec![0; n];
        for p in &self.pairs {
            count[p.i] += 1;
            count[p.j] += 1;
        }
        count
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_chain_of_three_touching_spheres_has_two_contacts() {
        let s = |x: f64| Sphere::at_rest(Vec3::new(x, 0.0, 0.5), 0.5);
        let spheres = [s(0.0), s(0.99), s(1.98), s(5.0)];
        let floor = WallGeometry::HalfSpace {
            point_m: Vec3::zeros(),
            normal: Vec3::z(),
        };
        let c = Contacts::find(&spheres, &[floor]);
        assert_eq!(c.pairs.len(), 2);
        assert!((c.pairs[0].overlap_m - 0.01).abs() < 1e-12);
        assert_eq!(c.pairs[0].r_eff_m, 0.25);
        assert_eq!(c.per_sphere(4), vec![1, 2, 1, 0]);
        // Resting exactly on the floor is no overlap.
        assert!(c.walls.is_empty());
    }
}

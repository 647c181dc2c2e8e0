//! Wall geometry: for a sphere centre, the nearest point of each wall surface.
//! Walls are data (one list, switched on and off by events), not code paths,
//! so the GPU can hold them in one storage buffer.

use super::Vec3;

/// A hole in a horizontal plate, centred on the plate's point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Hole {
    Circle { radius_m: f64 },
    Rectangle { half_x_m: f64, half_y_m: f64 },
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum WallGeometry {
    /// Solid on the side opposite to `normal` (unit).
    HalfSpace { point_m: Vec3, normal: Vec3 },
    /// A thin horizontal plate at `center_m.z` with a hole around `center_m`,
    /// solid from both sides so spheres can fall through the hole.
    HoledPlate { center_m: Vec3, hole: Hole },
    /// A cylinder or a cone frustum around a vertical axis.
    Revolution(Revolution),
}

/// The surface swept around the vertical axis through `center_xy_m` by the
/// segment from (radius_bottom_m, z_bottom_m) to (radius_top_m, z_top_m): a
/// cylinder when the radii are equal, else a cone frustum. Thin, solid from
/// both sides.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Revolution {
    pub center_xy_m: [f64; 2],
    pub z_bottom_m: f64,
    pub radius_bottom_m: f64,
    pub z_top_m: f64,
    pub radius_top_m: f64,
}

impl Revolution {
    pub fn is_cylinder(&self) -> bool {
        self.radius_bottom_m == self.radius_top_m
    }

    pub fn height_m(&self) -> f64 {
        self.z_top_m - self.z_bottom_m
    }

    /// The unit vector from the nearest surface point to `x`, and the
    /// distance; None on the surface itself.
    fn nearest(&self, x: &Vec3) -> Option<(Vec3, f64)> {
        let dx = x.x - self.center_xy_m[0];
        let dy = x.y - self.center_xy_m[1];
        let rho = dx.hypot(dy);
        let radial = if rho > 0.0 {
            Vec3::new(dx / rho, dy / rho, 0.0)
        } else {
            Vec3::x()
        };
        // Nearest point of the generating segment in the (ρ, z) half-plane.
        let (ar, az) = (self.radius_bottom_m, self.z_bottom_m);
        let (sr, sz) = (self.radius_top_m - ar, self.z_top_m - az);
        let s = (((rho - ar) * sr + (x.z - az) * sz) / (sr * sr + sz * sz)).clamp(0.0, 1.0);
        let (nr, nz) = (rho - (ar + s * sr), x.z - (az + s * sz));
        let distance = nr.hypot(nz);
        if distance == 0.0 {
            return None;
        }
        Some(((nr * radial + nz * Vec3::z()) / distance, distance))
    }
}

/// The nearest wall point as seen from a sphere centre.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WallProximity {
    /// Unit vector from the wall to the centre.
    pub normal: Vec3,
    /// Centre–surface distance, m (negative behind a half-space).
    pub distance_m: f64,
}

impl WallGeometry {
    /// Nearest surface point of the wall to `x`, or `None` when it is further
    /// than `reach_m` (a contact needs distance < radius).
    pub fn proximity(&self, x: &Vec3, reach_m: f64) -> Option<WallProximity> {
        let (normal, distance_m) = match *self {
            WallGeometry::HalfSpace { point_m, normal } => (normal, (x - point_m).dot(&normal)),
            WallGeometry::HoledPlate { center_m, hole } => {
                let offset = x - center_m;
                let nearest = match hole {
                    Hole::Circle { radius_m } => {
                        let rho = offset.x.hypot(offset.y);
                        if rho >= radius_m {
                            Vec3::new(offset.x, offset.y, 0.0)
                        } else if rho > 0.0 {
                            Vec3::new(offset.x, offset.y, 0.0) * (radius_m / rho)
                        } else {
                            Vec3::new(radius_m, 0.0, 0.0)
                        }
                    }
                    Hole::Rectangle { half_x_m, half_y_m } => {
                        let gap_x = half_x_m - offset.x.abs();
                        let gap_y = half_y_m - offset.y.abs();
                        if gap_x <= 0.0 || gap_y <= 0.0 {
                            Vec3::new(offset.x, offset.y, 0.0)
                        } else if gap_x < gap_y {
                            Vec3::new(half_x_m.copysign(offset.x), offset.y, 0.0)
                        } else {
                            Vec3::new(offset.x, half_y_m.copysign(offset.y), 0.0)
                        }
                    }
                };
                unit_and_length(offset - nearest)?
            }
            WallGeometry::Revolution(r) => r.nearest(x)?,
        };
        (distance_m < reach_m).then_some(WallProximity { normal, distance_m })
    }
}

fn unit_and_length(v: Vec3) -> Option<(Vec3, f64)> {
    let length = v.norm();
    (length > 0.0).then(|| (v / length, length))
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn assert_close(a: Vec3, b: Vec3) {
        assert!((a - b).norm() < 1e-12, "{a:?} vs {b:?}");
    }

    #[test]
    fn half_space_distance_is_signed() {
        let floor = WallGeometry::HalfSpace {
            point_m: Vec3::zeros(),
            normal: Vec3::z(),
        };
        let p = floor.proximity(&Vec3::new(1.0, 2.0, 0.5), 1.0).unwrap();
        assert_eq!(p.distance_m, 0.5);
        assert_eq!(p.normal, Vec3::z());
        assert!(floor.proximity(&Vec3::new(0.0, 0.0, 2.0), 1.0).is_none());
    }

    #[test]
    fn holed_plate_pushes_away_from_the_rim_inside_the_hole() {
        let plate = WallGeometry::HoledPlate {
            center_m: Vec3::zeros(),
            hole: Hole::Rectangle {
                half_x_m: 0.01,
                half_y_m: 0.01,
            },
        };
        // Above the solid part: straight up, from either side.
        let above = plate.proximity(&Vec3::new(0.02, 0.0, 0.001), 1.0).unwrap();
        assert_relative_eq!(above.distance_m, 0.001);
        assert_close(above.normal, Vec3::z());
        let below = plate.proximity(&Vec3::new(0.02, 0.0, -0.001), 1.0).unwrap();
        assert_close(below.normal, -Vec3::z());
        // In the hole, 1 mm from the +x edge, in the plate's plane: sideways.
        let rim = plate.proximity(&Vec3::new(0.009, 0.0, 0.0), 1.0).unwrap();
        assert_relative_eq!(rim.distance_m, 0.001, epsilon = 1e-15);
        assert_close(rim.normal, -Vec3::x());
        // On the rim itself: no direction to push along, no contact.
        assert!(plate.proximity(&Vec3::new(0.01, 0.0, 0.0), 1.0).is_none());
        // Nearer the +y edge (3 mm) than the +x one (6 mm): pushed along −y.
        let rim = plate.proximity(&Vec3::new(0.004, 0.007, 0.0), 1.0).unwrap();
        assert_relative_eq!(rim.distance_m, 0.003, epsilon = 1e-15);
        assert_close(rim.normal, -Vec3::y());
    }

    #[test]
    fn circular_hole_rim_distance() {
        let plate = WallGeometry::HoledPlate {
            center_m: Vec3::new(0.0, 0.0, 0.1),
            hole: Hole::Circle { radius_m: 0.005 },
        };
        let p = plate.proximity(&Vec3::new(0.0, 0.002, 0.104), 1.0).unwrap();
        assert_relative_eq!(p.distance_m, 0.005, epsilon = 1e-15);
        assert_close(p.normal, Vec3::new(0.0, -0.6, 0.8));
        // On the hole's axis every rim point is as near: one of them, along
        // a unit normal (not NaN).
        let p = plate.proximity(&Vec3::new(0.0, 0.0, 0.104), 1.0).unwrap();
        assert_relative_eq!(p.distance_m, 0.005f64.hypot(0.004), epsilon = 1e-15);
        assert_relative_eq!(p.normal.norm(), 1.0, epsilon = 1e-12);
        assert_relative_eq!(p.normal.z, 0.004 / 0.005f64.hypot(0.004), epsilon = 1e-12);
    }

    /// The GPU engine encodes a revolution wall by its bottom and its
    /// height (tests/gpu.rs compares its contacts with the CPU's).
    #[test]
    fn a_frustum_has_the_height_between_its_ends_and_is_no_cylinder() {
        let frustum = Revolution {
            center_xy_m: [0.0, 0.0],
            z_bottom_m: 0.02,
            radius_bottom_m: 0.01,
            z_top_m: 0.09,
            radius_top_m: 0.03,
        };
        assert_relative_eq!(frustum.height_m(), 0.07, epsilon = 1e-15);
        assert!(!frustum.is_cylinder());
        let cylinder = Revolution {
            radius_top_m: 0.01,
            ..frustum
        };
        assert!(cylinder.is_cylinder());
    }

    /// A frustum off the origin, a point off its axis in x and y: the
    /// distance is the perpendicular one to the generating line in the
    /// (ρ, z) half-plane, |(p − a) × d| / |d|, and the normal that line's
    /// normal turned around the axis to the point's azimuth.
    #[test]
    fn an_off_centre_frustum_seen_from_an_off_axis_point() {
        let frustum = WallGeometry::Revolution(Revolution {
            center_xy_m: [0.1, -0.2],
            z_bottom_m: 0.02,
            radius_bottom_m: 0.01,
            z_top_m: 0.12,
            radius_top_m: 0.03,
        });
        // ρ = 0.01 at azimuth (0.6, 0.8), 0.05 above the bottom.
        let x = Vec3::new(0.1 + 0.006, -0.2 + 0.008, 0.07);
        let p = frustum.proximity(&x, 1.0).unwrap();
        let (dr, dz) = (0.02_f64, 0.1_f64);
        let length = dr.hypot(dz);
        let expected = (0.0 * dz - 0.05 * dr).abs() / length;
        assert_relative_eq!(p.distance_m, expected, max_relative = 1e-12);
        let (n_rho, n_z) = (-dz / length, dr / length);
        assert_close(p.normal, Vec3::new(0.6 * n_rho, 0.8 * n_rho, n_z));
        // On the axis of an off-centre cylinder: the radius away, along a
        // unit normal (any azimuth).
        let cylinder = WallGeometry::Revolution(Revolution {
            center_xy_m: [0.1, -0.2],
            z_bottom_m: 0.0,
            radius_bottom_m: 0.01,
            z_top_m: 0.1,
            radius_top_m: 0.01,
        });
        let p = cylinder
            .proximity(&Vec3::new(0.1, -0.2, 0.05), 1.0)
            .unwrap();
        assert_relative_eq!(p.distance_m, 0.01, max_relative = 1e-12);
        assert_relative_eq!(p.normal.norm(), 1.0, epsilon = 1e-12);
        assert_relative_eq!(p.normal.z, 0.0, epsilon = 1e-12);
    }

    #[test]
    fn cylinder_and_cone_distances() {
        let cylinder = WallGeometry::Revolution(Revolution {
            center_xy_m: [0.0, 0.0],
            z_bottom_m: 0.0,
            radius_bottom_m: 0.01,
            z_top_m: 0.1,
            radius_top_m: 0.01,
        });
        let p = cylinder
            .proximity(&Vec3::new(0.0, 0.007, 0.05), 1.0)
            .unwrap();
        assert_relative_eq!(p.distance_m, 0.003, epsilon = 1e-15);
        assert_close(p.normal, -Vec3::y());

        // 45° hopper: radius 0 at z = 0, radius 0.1 at z = 0.1. A point on the
        // axis at height h is h/√2 from the surface.
        let cone = WallGeometry::Revolution(Revolution {
            center_xy_m: [0.0, 0.0],
            z_bottom_m: 0.0,
            radius_bottom_m: 0.0,
            z_top_m: 0.1,
            radius_top_m: 0.1,
        });
        let p = cone.proximity(&Vec3::new(0.0, 0.0, 0.05), 1.0).unwrap();
        assert_relative_eq!(p.distance_m, 0.05 / 2f64.sqrt(), epsilon = 1e-15);
    }
}

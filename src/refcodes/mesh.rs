//! Triangle meshes of the walls that neither reference code has as a
//! primitive: a horizontal plate with an orifice, and surfaces of revolution
//! (cones; cylinders that do not span the domain). LIGGGHTS reads them as
//! ASCII STL, YADE as facets; both get the same triangles, so the two codes
//! see the same wall.

use std::f64::consts::PI;
use std::fmt::Write;

use crate::physics::walls::{Hole, Revolution};
use crate::physics::Vec3;

pub type Triangle = [Vec3; 3];

/// Segments of a polygonal circle. The polygon is inscribed: its edges lie at
/// most r(1 − cos(π/n)) = 3e-4 r inside the true circle for n = 128, well
/// below the overlaps of the standard cases (δ/R* of a few percent).
pub const CIRCLE_SEGMENTS: usize = 128;

/// A plate at height `center.z` covering the rectangle `[lo, hi]` in x, y,
/// with `hole` cut out around `center`. The triangulation is conforming (no
/// vertex lies on another triangle's edge), as LIGGGHTS requires of a mesh.
pub fn holed_plate(center: Vec3, hole: Hole, lo: [f64; 2], hi: [f64; 2]) -> Vec<Triangle> {
    let z = center.z;
    let at = |x: f64, y: f64| Vec3::new(x, y, z);
    match hole {
        // A 3 × 3 grid of rectangles whose middle one is the hole.
        Hole::Rectangle { half_x_m, half_y_m } => {
            let xs = [lo[0], center.x - half_x_m, center.x + half_x_m, hi[0]];
            let ys = [lo[1], center.y - half_y_m, center.y + half_y_m, hi[1]];
            let mut triangles = Vec::new();
            for i in 0..3 {
                for j in 0..3 {
                    if i == 1 && j == 1 {
                        continue;
                    }
                    let (a, b) = (at(xs[i], ys[j]), at(xs[i + 1], ys[j]));
                    let (c, d) = (at(xs[i + 1], ys[j + 1]), at(xs[i], ys[j + 1]));
                    triangles.push([a, b, c]);
                    triangles.push([a, c, d]);
                }
            }
            triangles
        }
        // Rays from the centre at the polygon's angles, the one nearest each
        // plate corner turned onto the corner; between consecutive rays, a
        // quad from the hole's rim to the plate's edge. (Adding the corner
        // rays instead would make sliver triangles, which LIGGGHTS refuses:
        // its minimum element angle is 0.26°.)
        Hole::Circle { radius_m } => {
            let corners = [
                (lo[0], lo[1]),
                (hi[0], lo[1]),
                (hi[0], hi[1]),
                (lo[0], hi[1]),
            ];
            let step = 2.0 * PI / CIRCLE_SEGMENTS as f64;
            let mut angles: Vec<f64> = (0..CIRCLE_SEGMENTS).map(|k| step * k as f64).collect();
            for &(x, y) in &corners {
                let t = (y - center.y).atan2(x - center.x).rem_euclid(2.0 * PI);
                let k = (t / step).round() as usize % CIRCLE_SEGMENTS;
                angles[k] = t;
            }
            angles.sort_by(f64::total_cmp);
            let rim = |t: f64| at(center.x + radius_m * t.cos(), center.y + radius_m * t.sin());
            let edge = |t: f64| {
                let (c, s) = (t.cos(), t.sin());
                // Distance along the ray to the first side of the rectangle it meets.
                let reach_x = if c > 1e-15 {
                    (hi[0] - center.x) / c
                } else if c < -1e-15 {
                    (lo[0] - center.x) / c
                } else {
                    f64::INFINITY
                };
                let reach_y = if s > 1e-15 {
                    (hi[1] - center.y) / s
                } else if s < -1e-15 {
                    (lo[1] - center.y) / s
                } else {
                    f64::INFINITY
                };
                let reach = reach_x.min(reach_y);
                at(center.x + reach * c, center.y + reach * s)
            };
            let mut triangles = Vec::new();
            for k in 0..angles.len() {
                let (t0, t1) = (angles[k], angles[(k + 1) % angles.len()]);
                let (a, b, c, d) = (rim(t0), edge(t0), edge(t1), rim(t1));
                triangles.push([a, b, c]);
                triangles.push([a, c, d]);
            }
            triangles
        }
    }
}

/// A surface of revolution as a band of quads.
pub fn revolution(surface: &Revolution) -> Vec<Triangle> {
    let center_xy = surface.center_xy_m;
    let (z_bottom, r_bottom) = (surface.z_bottom_m, surface.radius_bottom_m);
    let (z_top, r_top) = (surface.z_top_m, surface.radius_top_m);
    let ring = |k: usize, r: f64, z: f64| {
        let t = 2.0 * PI * (k % CIRCLE_SEGMENTS) as f64 / CIRCLE_SEGMENTS as f64;
        Vec3::new(center_xy[0] + r * t.cos(), center_xy[1] + r * t.sin(), z)
    };
    let mut triangles = Vec::new();
    for k in 0..CIRCLE_SEGMENTS {
        let (a, b) = (ring(k, r_bottom, z_bottom), ring(k + 1, r_bottom, z_bottom));
        let (c, d) = (ring(k + 1, r_top, z_top), ring(k, r_top, z_top));
        // A cone down to a point has degenerate bottom triangles: skip them.
        if r_bottom > 0.0 {
            triangles.push([a, b, c]);
        }
        if r_top > 0.0 {
            triangles.push([a, c, d]);
        } else {
            triangles.push([a, b, d]);
        }
    }
    triangles
}

pub fn area_m2(triangles: &[Triangle]) -> f64 {
    triangles
        .iter()
        .map(|[a, b, c]| 0.5 * (b - a).cross(&(c - a)).norm())
        .sum()
}

/// The smallest interior angle of the triangles, in degrees (180 for none).
pub fn smallest_angle_deg(triangles: &[Triangle]) -> f64 {
    let angle = |p: Vec3, a: Vec3, b: Vec3| {
        let (u, v) = (a - p, b - p);
        u.angle(&v).to_degrees()
    };
    triangles
        .iter()
        .flat_map(|&[a, b, c]| [angle(a, b, c), angle(b, c, a), angle(c, a, b)])
        .map(|x| if x.is_finite() { x } else { 0.0 })
        .fold(180.0, f64::min)
}

/// Smallest element angle the exported meshes may have: LIGGGHTS refuses
/// elements below 0.26° ("all mesh elements lost"); twice that as margin.
pub const MIN_ELEMENT_ANGLE_DEG: f64 = 0.5;

/// ASCII STL with full-precision coordinates; `name` is written as a
/// comment (`script_text::comment`), so no character of it can end the line.
pub fn ascii_stl(name: &str, triangles: &[Triangle]) -> String {
    let name = super::script_text::comment(name).replace(' ', "_");
    let mut out = format!("solid {name}\n");
    for [a, b, c] in triangles {
        let n = (b - a).cross(&(c - a)).normalize();
        let _ = writeln!(out, "  facet normal {:e} {:e} {:e}", n.x, n.y, n.z);
        out.push_str("    outer loop\n");
        for v in [a, b, c] {
            let _ = writeln!(out, "      vertex {:e} {:e} {:e}", v.x, v.y, v.z);
        }
        out.push_str("    endloop\n  endfacet\n");
    }
    let _ = writeln!(out, "endsolid {name}");
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn rectangular_orifice_plate_has_the_plate_area_less_the_hole() {
        let hole = Hole::Rectangle {
            half_x_m: 0.01,
            half_y_m: 0.005,
        };
        let t = holed_plate(Vec3::zeros(), hole, [-0.02, -0.03], [0.02, 0.03]);
        assert_eq!(t.len(), 16);
        assert_relative_eq!(area_m2(&t), 0.04 * 0.06 - 0.02 * 0.01, max_relative = 1e-12);
    }

    #[test]
    fn circular_orifice_plate_has_the_plate_area_less_the_polygon() {
        let r = 0.005;
        let t = holed_plate(
            Vec3::new(0.001, 0.0, 0.2),
            Hole::Circle { radius_m: r },
            [-0.02, -0.02],
            [0.02, 0.02],
        );
        let n = CIRCLE_SEGMENTS as f64;
        // The inscribed polygon (the vertices turned onto the corners change
        // its area by far less than the tolerance).
        let polygon = 0.5 * n * r * r * (2.0 * PI / n).sin();
        assert_relative_eq!(area_m2(&t), 0.04 * 0.04 - polygon, max_relative = 1e-6);
        assert!(t.iter().flatten().all(|v| v.z == 0.2));
    }

    #[test]
    fn no_triangle_has_an_angle_below_liggghts_minimum() {
        let min_angle_deg = |[a, b, c]: &Triangle| {
            let angle = |p: &Vec3, q: &Vec3, r: &Vec3| (q - p).angle(&(r - p)).to_degrees();
            angle(a, b, c).min(angle(b, c, a)).min(angle(c, a, b))
        };
        for (lo, hi) in [
            ([-0.02, -0.015], [0.02, 0.015]),
            ([-0.021, -0.021], [0.021, 0.021]),
        ] {
            let t = holed_plate(Vec3::zeros(), Hole::Circle { radius_m: 0.006 }, lo, hi);
            let worst = t.iter().map(min_angle_deg).fold(f64::INFINITY, f64::min);
            // LIGGGHTS refuses elements with an angle below 0.256°; keep a
            // factor of 2 (the long radial quads of a 128-gon reach 0.79°).
            assert!(worst > 0.52, "smallest angle {worst}°");
        }
    }

    #[test]
    fn frustum_area_matches_the_lateral_surface() {
        let (r1, r2, h): (f64, f64, f64) = (0.005, 0.02, 0.03);
        let frustum = |bottom: f64| Revolution {
            center_xy_m: [0.0, 0.0],
            z_bottom_m: 0.0,
            radius_bottom_m: bottom,
            z_top_m: h,
            radius_top_m: r2,
        };
        let t = revolution(&frustum(r1));
        let slant = (h * h + (r2 - r1).powi(2)).sqrt();
        assert_relative_eq!(area_m2(&t), PI * (r1 + r2) * slant, max_relative = 1e-3);
        let cone = revolution(&frustum(0.0));
        assert_eq!(cone.len(), CIRCLE_SEGMENTS);
    }

    #[test]
    fn stl_lists_every_triangle() {
        let t = revolution(&Revolution {
            center_xy_m: [0.0, 0.0],
            z_bottom_m: 0.0,
            radius_bottom_m: 0.01,
            z_top_m: 0.1,
            radius_top_m: 0.01,
        });
        let stl = ascii_stl("wall", &t);
        assert_eq!(stl.matches("facet normal").count(), t.len());
        assert!(stl.starts_with("solid wall\n") && stl.ends_with("endsolid wall\n"));
    }
}

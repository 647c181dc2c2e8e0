//! Wall shapes: each `[[walls]]` table becomes the surfaces the engines
//! track.

use super::Validator;
use crate::error::InputError;
use crate::physics::walls::{Hole, Revolution, WallGeometry};
use crate::physics::Vec3;
use crate::scenario::spec::*;
use crate::scenario::*;

impl Validator<'_> {
    pub(super) fn wall_geometry(
        &self,
        key: &str,
        shape: &ShapeSpec,
        domain: &Domain,
    ) -> Result<Vec<WallGeometry>, InputError> {
        let k = |name: &str| format!("{key}.{name}");
        Ok(match shape {
            ShapeSpec::Plane {
                point_m,
                normal,
                hole,
            } => {
                let point_m = self.vec3(&k("point_m"), *point_m)?;
                let n = self.vec3(&k("normal"), *normal)?;
                if n.norm() == 0.0 {
                    return Err(self.err(
                        &k("normal"),
                        "the normal is zero",
                        "give a non-zero normal",
                    ));
                }
                let normal = n.normalize();
                match hole {
                    None => vec![WallGeometry::HalfSpace { point_m, normal }],
                    Some(hole) => {
                        if normal.x != 0.0 || normal.y != 0.0 {
                            return Err(self.err(
                                &k("normal"),
                                "a plane with a hole must be horizontal",
                                "use normal = [0, 0, 1]",
                            ));
                        }
                        let hole = match *hole {
                            HoleSpec::Circle { radius_m } => Hole::Circle {
                                radius_m: self.positive(&k("hole.radius_m"), radius_m)?,
                            },
                            HoleSpec::Rectangle { size_x_m, size_y_m } => Hole::Rectangle {
                                half_x_m: 0.5 * self.positive(&k("hole.size_x_m"), size_x_m)?,
                                half_y_m: 0.5 * self.positive(&k("hole.size_y_m"), size_y_m)?,
                            },
                        };
                        // The plate spans the domain's x–y extent; the
                        // hole must leave some of it on every side.
                        let (lo, hi) = (domain.min_m, domain.max_m);
                        let (hx, hy) = match hole {
                            Hole::Circle { radius_m } => (radius_m, radius_m),
                            Hole::Rectangle { half_x_m, half_y_m } => (half_x_m, half_y_m),
                        };
                        if point_m.x - hx <= lo.x
                            || point_m.x + hx >= hi.x
                            || point_m.y - hy <= lo.y
                            || point_m.y + hy >= hi.y
                        {
                            return Err(self.err(
                                &k("hole"),
                                format!(
                                    "the hole spans x {:.4} .. {:.4} m, y {:.4} .. {:.4} m, reaching the domain's side (x {} .. {} m, y {} .. {} m): the plate would have no rim",
                                    point_m.x - hx,
                                    point_m.x + hx,
                                    point_m.y - hy,
                                    point_m.y + hy,
                                    lo.x,
                                    hi.x,
                                    lo.y,
                                    hi.y
                                ),
                                "make the hole smaller than the domain's x–y extent, or move point_m",
                            ));
                        }
                        vec![WallGeometry::HoledPlate {
                            center_m: point_m,
                            hole,
                        }]
                    }
                }
            }
            ShapeSpec::Box {
                min_m,
                max_m,
                open_faces,
            } => {
                let (lo, hi) = self.ordered_box(key, *min_m, *max_m)?;
                const FACES: [&str; 6] = ["-x", "+x", "-y", "+y", "-z", "+z"];
                for face in open_faces {
                    if !FACES.contains(&face.as_str()) {
                        return Err(self.err(
                            &k("open_faces"),
                            format!("unknown face `{face}`"),
                            "use any of -x, +x, -y, +y, -z, +z",
                        ));
                    }
                }
                let mut faces = Vec::new();
                for (f, name) in FACES.iter().enumerate() {
                    if open_faces.iter().any(|o| o == name) {
                        continue;
                    }
                    let axis = f / 2;
                    let (point_m, sign) = if f % 2 == 0 { (lo, 1.0) } else { (hi, -1.0) };
                    let mut normal = Vec3::zeros();
                    normal[axis] = sign;
                    faces.push(WallGeometry::HalfSpace { point_m, normal });
                }
                faces
            }
            ShapeSpec::Cylinder {
                center_xy_m,
                radius_m,
                z_min_m,
                z_max_m,
            } => {
                let r = self.positive(&k("radius_m"), *radius_m)?;
                self.revolution(key, *center_xy_m, *z_min_m, r, *z_max_m, r)?
            }
            ShapeSpec::Cone {
                center_xy_m,
                z_bottom_m,
                radius_bottom_m,
                z_top_m,
                radius_top_m,
            } => {
                let rb = self.non_negative(&k("radius_bottom_m"), *radius_bottom_m)?;
                let rt = self.non_negative(&k("radius_top_m"), *radius_top_m)?;
                if rb == 0.0 && rt == 0.0 {
                    return Err(self.err(
                        &k("radius_top_m"),
                        "both radii are zero",
                        "give the cone a positive radius at one end",
                    ));
                }
                self.revolution(key, *center_xy_m, *z_bottom_m, rb, *z_top_m, rt)?
            }
        })
    }

    pub(super) fn revolution(
        &self,
        key: &str,
        c: [f64; 2],
        z_bottom_m: f64,
        radius_bottom_m: f64,
        z_top_m: f64,
        radius_top_m: f64,
    ) -> Result<Vec<WallGeometry>, InputError> {
        for v in c {
            self.finite(&format!("{key}.center_xy_m"), v)?;
        }
        self.finite(&format!("{key}.z"), z_bottom_m)?;
        self.finite(&format!("{key}.z"), z_top_m)?;
        if z_bottom_m >= z_top_m {
            return Err(self.err(
                key,
                format!("the bottom height {z_bottom_m} m is not below the top height {z_top_m} m"),
                "give the lower height first",
            ));
        }
        Ok(vec![WallGeometry::Revolution(Revolution {
            center_xy_m: c,
            z_bottom_m,
            radius_bottom_m,
            z_top_m,
            radius_top_m,
        })])
    }
}

//! The sphere CSV: the one file format every engine starts from
//! (`initial.csv`) and that every snapshot is written in.
//!
//! Columns: `id, x_m, y_m, z_m, r_m, vx_m_s, vy_m_s, vz_m_s, wx_rad_s,
//! wy_rad_s, wz_rad_s`. On input, `x, y, z, r` (or their `_m` forms) are
//! required; velocities (`vx` or `vx_m_s`, …) and angular velocities (`wx` or
//! `wx_rad_s`, …) are optional and default to zero; `id` is ignored (the row
//! order is the id).

use std::io::Write;
use std::path::Path;

use crate::error::{InputError, Location};
use crate::physics::Vec3;

/// A sphere's full state, SI units.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Sphere {
    pub position_m: Vec3,
    pub radius_m: f64,
    pub velocity_m_s: Vec3,
    pub angular_velocity_rad_s: Vec3,
}

impl Sphere {
    pub fn at_rest(position_m: Vec3, radius_m: f64) -> Self {
        Sphere {
            position_m,
            radius_m,
            velocity_m_s: Vec3::zeros(),
            angular_velocity_rad_s: Vec3::zeros(),
        }
    }
}

pub const HEADER: [&str; 11] = [
    "id", "x_m", "y_m", "z_m", "r_m", "vx_m_s", "vy_m_s", "vz_m_s", "wx_rad_s", "wy_rad_s",
    "wz_rad_s",
];

/// Writes spheres with their ids. Floats are printed in Rust's shortest
/// round-trip form, so reading the file back gives the same bits.
pub fn write_csv<W: Write>(out: W, spheres: &[(usize, Sphere)]) -> std::io::Result<()> {
    let mut w = csv::Writer::from_writer(out);
    w.write_record(HEADER)?;
    for (id, s) in spheres {
        let (p, v, w_) = (s.position_m, s.velocity_m_s, s.angular_velocity_rad_s);
        let values = [p.x, p.y, p.z, s.radius_m, v.x, v.y, v.z, w_.x, w_.y, w_.z];
        let mut row = vec![id.to_string()];
        row.extend(values.iter().map(f64::to_string));
        w.write_record(&row)?;
    }
    w.flush()
}

/// Column of each quantity, found by either of its accepted names.
struct Columns {
    position: [usize; 3],
    radius: usize,
    velocity: [Option<usize>; 3],
    angular_velocity: [Option<usize>; 3],
}

fn find(header: &csv::StringRecord, names: &[&str]) -> Option<usize> {
    header.iter().position(|h| names.contains(&h.trim()))
}

impl Columns {
    fn from_header(file: &Path, header: &csv::StringRecord) -> Result<Self, InputError> {
        let required = |short: &str, long: &str| {
            find(header, &[short, long]).ok_or_else(|| {
                InputError::line(
                    file,
                    1,
                    format!("the header has no `{long}` (or `{short}`) column"),
                    "the header must name x_m, y_m, z_m and r_m (meters)",
                )
            })
        };
        let optional = |short: &str, long: &str| find(header, &[short, long]);
        Ok(Columns {
            position: [
                required("x", "x_m")?,
                required("y", "y_m")?,
                required("z", "z_m")?,
            ],
            radius: required("r", "r_m")?,
            velocity: [
                optional("vx", "vx_m_s"),
                optional("vy", "vy_m_s"),
                optional("vz", "vz_m_s"),
            ],
            angular_velocity: [
                optional("wx", "wx_rad_s"),
                optional("wy", "wy_rad_s"),
                optional("wz", "wz_rad_s"),
            ],
        })
    }
}

/// Reads a sphere CSV; every error names the file and the line.
pub fn read_csv(file: &Path) -> Result<Vec<Sphere>, InputError> {
    Ok(read_csv_with_lines(file)?
        .into_iter()
        .map(|(_, s)| s)
        .collect())
}

/// As `read_csv`, with the line each sphere was read from (for later
/// checks that name it).
pub fn read_csv_with_lines(file: &Path) -> Result<Vec<(u64, Sphere)>, InputError> {
    let text = std::fs::read_to_string(file).map_err(|e| {
        InputError::new(
            file,
            Location::File,
            format!("cannot read the sphere file: {e}"),
            "check the path (relative paths are from the scenario file's folder)",
        )
    })?;
    parse_csv_with_lines(file, &text)
}

/// Parses sphere CSV text; `file` only names the source in errors.
pub fn parse_csv(file: &Path, text: &str) -> Result<Vec<Sphere>, InputError> {
    Ok(parse_csv_with_lines(file, text)?
        .into_iter()
        .map(|(_, s)| s)
        .collect())
}

fn parse_csv_with_lines(file: &Path, text: &str) -> Result<Vec<(u64, Sphere)>, InputError> {
    let mut reader = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .comment(Some(b'#'))
        .from_reader(text.as_bytes());
    let header = reader
        .headers()
        .map_err(|e| InputError::line(file, 1, format!("unreadable header: {e}"), ""))?
        .clone();
    let columns = Columns::from_header(file, &header)?;
    let mut spheres = Vec::new();
    for record in reader.records() {
        let record = record.map_err(|e| {
            let line = e.position().map_or(0, |p| p.line());
            InputError::line(
                file,
                line,
                format!("malformed row: {e}"),
                "every row needs as many fields as the header",
            )
        })?;
        let line = record.position().map_or(0, |p| p.line());
        let value = |column: usize| -> Result<f64, InputError> {
            let text = record.get(column).unwrap_or("");
            let name = &header[column];
            let v: f64 = text.parse().map_err(|_| {
                InputError::line(
                    file,
                    line,
                    format!("column `{name}`: `{text}` is not a number"),
                    "write a decimal number in SI units",
                )
            })?;
            if !v.is_finite() {
                return Err(InputError::line(
                    file,
                    line,
                    format!("column `{name}`: {v} is not finite"),
                    "write a finite number",
                ));
            }
            Ok(v)
        };
        let optional = |column: Option<usize>| column.map_or(Ok(0.0), value);
        let p = columns.position;
        let v = columns.velocity;
        let w = columns.angular_velocity;
        let sphere = Sphere {
            position_m: Vec3::new(value(p[0])?, value(p[1])?, value(p[2])?),
            radius_m: value(columns.radius)?,
            velocity_m_s: Vec3::new(optional(v[0])?, optional(v[1])?, optional(v[2])?),
            angular_velocity_rad_s: Vec3::new(optional(w[0])?, optional(w[1])?, optional(w[2])?),
        };
        if sphere.radius_m <= 0.0 {
            return Err(InputError::line(
                file,
                line,
                format!("radius {} m is not positive", sphere.radius_m),
                "every sphere needs r_m > 0",
            ));
        }
        spheres.push((line, sphere));
    }
    if spheres.is_empty() {
        return Err(InputError::new(
            file,
            Location::File,
            "the sphere file has no rows",
            "add one row per sphere below the header",
        ));
    }
    Ok(spheres)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn written_spheres_read_back_bit_identical() {
        let s = Sphere {
            position_m: Vec3::new(0.1, -1.0 / 3.0, 2e-7),
            radius_m: 0.0016180339887,
            velocity_m_s: Vec3::new(1.0, 0.0, -0.3),
            angular_velocity_rad_s: Vec3::new(0.0, std::f64::consts::PI, 0.0),
        };
        let mut bytes = Vec::new();
        write_csv(&mut bytes, &[(0, s)]).unwrap();
        let back = parse_csv(Path::new("x.csv"), std::str::from_utf8(&bytes).unwrap()).unwrap();
        assert_eq!(back, vec![s]);
    }

    #[test]
    fn short_names_and_missing_velocities_are_accepted() {
        let back = parse_csv(Path::new("x.csv"), "x,y,z,r\n0,0,1,0.5\n").unwrap();
        assert_eq!(back[0].velocity_m_s, Vec3::zeros());
        assert_eq!(back[0].radius_m, 0.5);
    }

    #[test]
    fn errors_name_the_line() {
        let err =
            parse_csv(Path::new("s.csv"), "x_m,y_m,z_m,r_m\n0,0,0,1\n0,0,abc,1\n").unwrap_err();
        assert_eq!(err.location, Location::Line(3));
        assert!(err.message.contains("z_m"), "{err}");
        let err = parse_csv(Path::new("s.csv"), "x_m,y_m,z_m,r_m\n0,0,0\n").unwrap_err();
        assert_eq!(err.location, Location::Line(2));
        let err = parse_csv(Path::new("s.csv"), "x_m,y_m,r_m\n0,0,0\n").unwrap_err();
        assert!(err.message.contains("z_m"), "{err}");
        let err = parse_csv(Path::new("s.csv"), "x,y,z,r\n0,0,0,-1\n").unwrap_err();
        assert_eq!(err.location, Location::Line(2));
    }
}

//! The sphere CSV: the one file format every engine starts from
//! (`initial.csv`) and that every snapshot is written in.
//!
//! Columns: `id, x_m, y_m, z_m, r_m, vx_m_s, vy_m_s, vz_m_s, wx_rad_s,
//! wy_rad_s, wz_rad_s`. On input, `x, y, z, r` (or their `_m` forms) are
//! required; velocities (`vx` or `vx_m_s`, …) and angular velocities (`wx` or
//! `wx_rad_s`, …) are optional and default to zero. An `id` column, if
//! present, must read 0, 1, 2, … in row order: talus numbers spheres by
//! row, and a file whose ids say otherwise would be silently renumbered.
//! Unknown and repeated columns are refused, as unknown TOML keys are.

use std::io::Write;
use std::path::Path;

use crate::error::{InputError, Location};
use crate::physics::sphere::Sphere;
use crate::physics::Vec3;

pub const HEADER: [&str; 11] = [
    "id", "x_m", "y_m", "z_m", "r_m", "vx_m_s", "vy_m_s", "vz_m_s", "wx_rad_s", "wy_rad_s",
    "wz_rad_s",
];

/// Writes spheres with their ids. Floats are printed in Rust's shortest
/// round-trip form, so reading the file back gives the same bits.
pub fn write_csv<W: Write>(out: W, spheres: &[(usize, Sphere)]) -> std::io::Result<()> {
    write_csv_with_materials(out, spheres, None)
}

/// As `write_csv`, with a last `material` column of each sphere's
/// material name when `materials` gives them (by row).
pub fn write_csv_with_materials<W: Write>(
    out: W,
    spheres: &[(usize, Sphere)],
    materials: Option<&[&str]>,
) -> std::io::Result<()> {
    let mut w = csv::Writer::from_writer(out);
    let mut header: Vec<&str> = HEADER.to_vec();
    if materials.is_some() {
        header.push(MATERIAL_COLUMN.1);
    }
    w.write_record(&header)?;
    for (k, (id, s)) in spheres.iter().enumerate() {
        let (p, v, w_) = (s.position_m, s.velocity_m_s, s.angular_velocity_rad_s);
        let values = [p.x, p.y, p.z, s.radius_m, v.x, v.y, v.z, w_.x, w_.y, w_.z];
        let mut row = vec![id.to_string()];
        row.extend(values.iter().map(f64::to_string));
        if let Some(names) = materials {
            row.push(names[k].to_string());
        }
        w.write_record(&row)?;
    }
    w.flush()
}

/// The optional column naming each row's material (a `[materials]` name).
const MATERIAL_COLUMN: (&str, &str) = ("material", "material");

/// The accepted names of each input column (short, long), `id` first.
const INPUT_COLUMNS: [(&str, &str); 11] = [
    ("id", "id"),
    ("x", "x_m"),
    ("y", "y_m"),
    ("z", "z_m"),
    ("r", "r_m"),
    ("vx", "vx_m_s"),
    ("vy", "vy_m_s"),
    ("vz", "vz_m_s"),
    ("wx", "wx_rad_s"),
    ("wy", "wy_rad_s"),
    ("wz", "wz_rad_s"),
];

/// Column of each quantity, found by either of its accepted names.
struct Columns {
    id: Option<usize>,
    /// Each row's material, by name (input only).
    material: Option<usize>,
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
        let known = || {
            INPUT_COLUMNS
                .iter()
                .map(|(_, long)| *long)
                .collect::<Vec<_>>()
                .join(", ")
        };
        let mut seen: Vec<&str> = Vec::new();
        for (k, h) in header.iter().enumerate() {
            let h = h.trim();
            let Some(&(short, long)) = INPUT_COLUMNS
                .iter()
                .chain([&MATERIAL_COLUMN])
                .find(|(s, l)| h == *s || h == *l)
            else {
                return Err(InputError::line(
                    file,
                    1,
                    format!("column {} is named {h:?}, which talus does not read", k + 1),
                    format!(
                        "remove the column, or use the known names: {}, material (or their short forms x, y, z, r, vx, …)",
                        known()
                    ),
                ));
            };
            if seen.contains(&long) {
                return Err(InputError::line(
                    file,
                    1,
                    format!("column {} ({h:?}) repeats `{long}` (or `{short}`)", k + 1),
                    "give each quantity one column",
                ));
            }
            seen.push(long);
        }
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
            id: find(header, &["id"]),
            material: find(header, &[MATERIAL_COLUMN.0]),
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
        .map(|row| row.sphere)
        .collect())
}

/// One row of an input sphere file.
#[derive(Debug, Clone, PartialEq)]
pub struct SphereRow {
    /// The file's line, for later checks that name it.
    pub line: u64,
    pub sphere: Sphere,
    /// The `material` column's name, if the file has one and the row
    /// fills it.
    pub material: Option<String>,
}

/// As `read_csv`, with each row's line and material name.
pub fn read_csv_with_lines(file: &Path) -> Result<Vec<SphereRow>, InputError> {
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
        .map(|row| row.sphere)
        .collect())
}

pub fn parse_csv_with_lines(file: &Path, text: &str) -> Result<Vec<SphereRow>, InputError> {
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
        if let Some(column) = columns.id {
            let text = record.get(column).unwrap_or("");
            if text.parse::<usize>() != Ok(spheres.len()) {
                return Err(InputError::line(
                    file,
                    line,
                    format!(
                        "id `{text}` on the row of sphere {}: ids must read 0, 1, 2, … in row order",
                        spheres.len()
                    ),
                    "number the rows 0, 1, 2, … (talus numbers spheres by row), or remove the id column",
                ));
            }
        }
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
        let material = columns
            .material
            .and_then(|c| record.get(c))
            .filter(|name| !name.is_empty())
            .map(str::to_string);
        spheres.push(SphereRow {
            line,
            sphere,
            material,
        });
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
    fn a_material_column_names_each_row_and_may_be_left_empty() {
        let rows = parse_csv_with_lines(
            Path::new("x.csv"),
            "x,y,z,r,material\n0,0,1,0.5,steel\n0,0,3,0.5,\n",
        )
        .unwrap();
        assert_eq!(rows[0].material.as_deref(), Some("steel"));
        assert_eq!(rows[1].material, None);
        assert_eq!(rows[1].line, 3);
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

    #[test]
    fn ids_must_follow_the_rows_and_columns_must_be_known_and_single() {
        let ok = "id,x,y,z,r\n0,0,0,0,1\n1,3,0,0,1\n";
        assert_eq!(parse_csv(Path::new("s.csv"), ok).unwrap().len(), 2);
        for (text, line, words) in [
            ("id,x,y,z,r\n3,0,0,0,1\n7,3,0,0,1\n", 2, "id `3`"),
            ("id,x,y,z,r\n0,0,0,0,1\n0,3,0,0,1\n", 3, "id `0`"),
            ("id,x,y,z,r\n0,0,0,0,1\nx,3,0,0,1\n", 3, "id `x`"),
            ("x,y,z,r,density\n0,0,0,1,2500\n", 1, "\"density\""),
            ("x,y,z,r,color\n0,0,0,1,red\n", 1, "\"color\""),
            ("x,y,z,r,x_m\n0,0,0,1,0\n", 1, "repeats `x_m`"),
            ("x,y,z,r,r\n0,0,0,1,1\n", 1, "repeats `r_m`"),
        ] {
            let err = parse_csv(Path::new("s.csv"), text).unwrap_err();
            assert_eq!(err.location, Location::Line(line), "{text}: {err}");
            assert!(err.to_string().contains(words), "{text}: {err}");
        }
    }
}

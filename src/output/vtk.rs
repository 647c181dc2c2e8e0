//! Legacy VTK polydata: one vertex per sphere with its radius, id, velocity
//! and angular velocity, which ParaView opens directly (Glyph by `radius_m`).

use std::io::{self, Write};

use crate::record::Snapshot;

pub fn write_polydata<W: Write>(w: &mut W, snapshot: &Snapshot) -> io::Result<()> {
    let n = snapshot.spheres.len();
    writeln!(w, "# vtk DataFile Version 3.0")?;
    writeln!(w, "talus snapshot t = {} s", snapshot.t_s)?;
    writeln!(w, "ASCII")?;
    writeln!(w, "DATASET POLYDATA")?;
    writeln!(w, "POINTS {n} double")?;
    for (_, s) in &snapshot.spheres {
        let x = s.position_m;
        writeln!(w, "{} {} {}", x.x, x.y, x.z)?;
    }
    writeln!(w, "VERTICES {n} {}", 2 * n)?;
    for k in 0..n {
        writeln!(w, "1 {k}")?;
    }
    writeln!(w, "POINT_DATA {n}")?;
    writeln!(w, "SCALARS radius_m double 1")?;
    writeln!(w, "LOOKUP_TABLE default")?;
    for (_, s) in &snapshot.spheres {
        writeln!(w, "{}", s.radius_m)?;
    }
    writeln!(w, "SCALARS id int 1")?;
    writeln!(w, "LOOKUP_TABLE default")?;
    for (id, _) in &snapshot.spheres {
        writeln!(w, "{id}")?;
    }
    writeln!(w, "VECTORS velocity_m_s double")?;
    for (_, s) in &snapshot.spheres {
        let v = s.velocity_m_s;
        writeln!(w, "{} {} {}", v.x, v.y, v.z)?;
    }
    writeln!(w, "VECTORS angular_velocity_rad_s double")?;
    for (_, s) in &snapshot.spheres {
        let o = s.angular_velocity_rad_s;
        writeln!(w, "{} {} {}", o.x, o.y, o.z)?;
    }
    Ok(())
}

//! LIGGGHTS-PUBLIC 3.8: the input script and `read_data` file of a scenario,
//! and the parser of the state dump it writes (`dump custom`, sorted by id,
//! full precision).
//!
//! Atom ids are talus ids + 1 (LIGGGHTS ids start at 1). Spheres are removed
//! by the simulation box: its floor is the scenario's removal plane, so a
//! sphere that falls through is lost (`thermo_modify lost ignore`), which is
//! talus's removal.

use std::fmt::Write;
use std::path::Path;

use super::script_text::comment;
use super::state::{check_id, StateDump};
use super::{mesh, num, write_files, Code, Plan, WallForm};
use crate::error::{Error, InputError, Result};
use crate::physics::law::ContactLaw;
use crate::physics::sphere::Sphere;
use crate::physics::Vec3;
use crate::scenario::{Model, Scenario};

pub const SCRIPT: &str = "in.talus";
pub const DATA: &str = "spheres.data";
pub const DUMP: &str = "dump.state";

/// Writes the input script, the data file and the wall meshes into `dir`
/// (created only once every file is made).
pub fn export(scenario: &Scenario, dir: &Path) -> Result<()> {
    write_files(dir, &files(scenario)?)
}

/// The exported files, (name, contents), made in memory.
pub fn files(scenario: &Scenario) -> Result<Vec<(String, Vec<u8>)>> {
    let plan = Plan::new(scenario, Code::Liggghts)?;
    let mut files = vec![(DATA.to_string(), data_file(scenario, &plan).into_bytes())];
    for w in &plan.walls {
        if let WallForm::Mesh(triangles) = &w.form {
            files.push((
                mesh_file(w.index),
                mesh::ascii_stl(&w.name, triangles).into_bytes(),
            ));
        }
    }
    files.push((SCRIPT.to_string(), script(scenario, &plan).into_bytes()));
    Ok(files)
}

/// Whether LIGGGHTS must be told `hard_particles yes`: it refuses Young's
/// moduli above 1e9 Pa without it (glass, steel, aluminium all need it).
fn needs_hard_particles(plan: &Plan) -> bool {
    plan.materials.iter().any(|m| m.youngs_modulus_pa > 1e9)
}

/// The one `fix wall/gran` of all enabled mesh walls (LIGGGHTS allows
/// a single mesh wall fix, with several meshes), or `None` if none is on.
fn mesh_wall_fix(scenario: &Scenario, plan: &Plan, enabled: &[bool]) -> Option<String> {
    let meshes: Vec<String> = plan
        .walls
        .iter()
        .filter(|w| matches!(w.form, WallForm::Mesh(_)) && enabled[w.index])
        .map(|w| format!("mesh_{}", w.index))
        .collect();
    (!meshes.is_empty()).then(|| {
        format!(
            "fix {MESH_WALLS} all wall/gran model {} tangential history mesh n_meshes {} meshes {}",
            model_keyword(scenario),
            meshes.len(),
            meshes.join(" ")
        )
    })
}

/// The fix id of the mesh walls.
const MESH_WALLS: &str = "wall_meshes";

fn mesh_file(wall: usize) -> String {
    format!("wall_{wall}.stl")
}

/// The simulation box: the domain, with its floor raised to the removal plane.
fn sim_box(scenario: &Scenario) -> (Vec3, Vec3) {
    let mut lo = scenario.domain.min_m;
    if let Some(d) = scenario.discharge {
        lo.z = lo.z.max(d.remove_below_z_m);
    }
    (lo, scenario.domain.max_m)
}

fn data_file(scenario: &Scenario, plan: &Plan) -> String {
    let (lo, hi) = sim_box(scenario);
    let mut out = format!(
        "LIGGGHTS data file written by talus from {} ({})\n\n{} atoms\n{} atom types\n\n",
        comment(&scenario.path.display().to_string()),
        comment(&scenario.name),
        scenario.spheres.len(),
        plan.materials.len()
    );
    for (a, axis) in ["x", "y", "z"].iter().enumerate() {
        let _ = writeln!(out, "{} {} {axis}lo {axis}hi", num(lo[a]), num(hi[a]));
    }
    out.push_str("\nAtoms\n\n");
    for (id, s) in scenario.spheres.iter().enumerate() {
        let x = s.position_m;
        let _ = writeln!(
            out,
            "{} {} {} {} {} {} {}",
            id + 1,
            scenario.sphere_materials[id] as usize + 1,
            num(2.0 * s.radius_m),
            num(scenario.material_of(id).density_kg_m3),
            num(x.x),
            num(x.y),
            num(x.z)
        );
    }
    out.push_str("\nVelocities\n\n");
    for (id, s) in scenario.spheres.iter().enumerate() {
        let (v, w) = (s.velocity_m_s, s.angular_velocity_rad_s);
        let _ = writeln!(
            out,
            "{} {} {} {} {} {} {}",
            id + 1,
            num(v.x),
            num(v.y),
            num(v.z),
            num(w.x),
            num(w.y),
            num(w.z)
        );
    }
    out
}

fn model_keyword(scenario: &Scenario) -> &'static str {
    match scenario.run.model {
        Model::Dem(ContactLaw::Hooke { .. }) => "hooke",
        _ => "hertz",
    }
}

fn wall_fix(scenario: &Scenario, w: &super::PlannedWall) -> String {
    let model = model_keyword(scenario);
    let head = format!(
        "fix wall_{} all wall/gran model {model} tangential history",
        w.index
    );
    match &w.form {
        WallForm::AxisPlane { axis, value_m } => format!(
            "{head} primitive type {} {}plane {}",
            w.material_type,
            ["x", "y", "z"][*axis],
            num(*value_m)
        ),
        WallForm::ZCylinder {
            center_xy_m,
            radius_m,
        } => format!(
            "{head} primitive type {} zcylinder {} {} {}",
            w.material_type,
            num(*radius_m),
            num(center_xy_m[0]),
            num(center_xy_m[1])
        ),
        WallForm::Mesh(_) => unreachable!("mesh walls share one fix (mesh_wall_fix)"),
    }
}

fn script(scenario: &Scenario, plan: &Plan) -> String {
    let n_types = plan.materials.len();
    let list = |f: &dyn Fn(&crate::physics::material::Material) -> f64| {
        plan.materials
            .iter()
            .map(|m| num(f(m)))
            .collect::<Vec<_>>()
            .join(" ")
    };
    let matrix = |f: &dyn Fn((f64, f64)) -> f64| {
        let mut values = Vec::new();
        for a in 1..=n_types {
            for b in 1..=n_types {
                values.push(num(f(plan.pair_rules(a, b))));
            }
        }
        values.join(" ")
    };
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# LIGGGHTS-PUBLIC 3.8 input written by talus from {} ({}).\n\
         # Do not edit: regenerate with `talus export SCENARIO --to liggghts`.\n\
         # Run: liggghts -in {SCRIPT} (in this folder)",
        comment(&scenario.path.display().to_string()),
        comment(&scenario.name)
    );
    s.push_str(
        "atom_style granular\natom_modify map array\nboundary f f f\nnewton off\n\
         communicate single vel yes\nunits si\n",
    );
    // Under MPI, split the box across x and y only: split along z (the
    // default grid's choice for a tall box), a settled bed sits on the
    // lowest rank and the others idle. Serial, this is `1 1 1`.
    s.push_str("processors * * 1\n");
    if needs_hard_particles(plan) {
        s.push_str("# Young's moduli above 1e9 Pa: LIGGGHTS asks for this\nhard_particles yes\n");
    }
    let _ = writeln!(s, "read_data {DATA}");
    // Skin: one largest radius, as LIGGGHTS examples use; neighbour lists
    // are rebuilt whenever a sphere has moved half of it.
    let _ = writeln!(
        s,
        "neighbor {} bin\nneigh_modify delay 0",
        num(scenario.max_radius_m())
    );
    let _ = writeln!(
        s,
        "fix m1 all property/global youngsModulus peratomtype {}",
        list(&|m| m.youngs_modulus_pa)
    );
    let _ = writeln!(
        s,
        "fix m2 all property/global poissonsRatio peratomtype {}",
        list(&|m| m.poisson_ratio)
    );
    let _ = writeln!(
        s,
        "fix m3 all property/global coefficientRestitution peratomtypepair {n_types} {}",
        matrix(&|(e, _)| e)
    );
    let _ = writeln!(
        s,
        "fix m4 all property/global coefficientFriction peratomtypepair {n_types} {}",
        matrix(&|(_, mu)| mu)
    );
    if let Model::Dem(ContactLaw::Hooke {
        characteristic_velocity_m_s,
    }) = scenario.run.model
    {
        let _ = writeln!(
            s,
            "fix m5 all property/global characteristicVelocity scalar {}",
            num(characteristic_velocity_m_s)
        );
    }
    let _ = writeln!(
        s,
        "pair_style gran model {} tangential history\npair_coeff * *",
        model_keyword(scenario)
    );
    let _ = writeln!(s, "timestep {}", num(scenario.run.dt_s));
    let g = scenario.gravity_m_s2;
    if g.norm() > 0.0 {
        let u = g / g.norm();
        let _ = writeln!(
            s,
            "fix gravity all gravity {} vector {} {} {}",
            num(g.norm()),
            num(u.x),
            num(u.y),
            num(u.z)
        );
    }
    s.push_str("fix integrate all nve/sphere\n");
    for w in &plan.walls {
        if let WallForm::Mesh(_) = w.form {
            let _ = writeln!(
                s,
                "fix mesh_{} all mesh/surface file {} type {}",
                w.index,
                mesh_file(w.index),
                w.material_type
            );
        }
    }
    let mut enabled: Vec<bool> = plan.walls.iter().map(|w| w.enabled_at_start).collect();
    let is_mesh = |w: &super::PlannedWall| matches!(w.form, WallForm::Mesh(_));
    for w in plan
        .walls
        .iter()
        .filter(|w| w.enabled_at_start && !is_mesh(w))
    {
        let _ = writeln!(
            s,
            "# wall `{}`\n{}",
            comment(&w.name),
            wall_fix(scenario, w)
        );
    }
    let mut meshes_fix = mesh_wall_fix(scenario, plan, &enabled);
    if let Some(fix) = &meshes_fix {
        let _ = writeln!(s, "# the mesh walls that are on\n{fix}");
    }
    let _ = writeln!(
        s,
        "thermo_style custom step atoms ke\nthermo {}\nthermo_modify lost ignore norm no",
        plan.dump_every_steps
    );
    let _ = writeln!(
        s,
        "dump state all custom {} {DUMP} id radius x y z vx vy vz omegax omegay omegaz",
        plan.dump_every_steps
    );
    let _ = writeln!(
        s,
        "dump_modify state sort id format \"%d{}\"",
        " %.17g".repeat(10)
    );
    let mut step = 0;
    for e in &plan.events {
        if e.step > step {
            let _ = writeln!(s, "run {}", e.step - step);
            step = e.step;
        }
        for &(wall, on) in &e.switches {
            let w = &plan.walls[wall];
            if is_mesh(w) || enabled[wall] == on {
                enabled[wall] = on;
                continue;
            }
            enabled[wall] = on;
            if on {
                let _ = writeln!(
                    s,
                    "# wall `{}` on at step {step}\n{}",
                    comment(&w.name),
                    wall_fix(scenario, w)
                );
            } else {
                let _ = writeln!(
                    s,
                    "# wall `{}` off at step {step}\nunfix wall_{wall}",
                    comment(&w.name)
                );
            }
        }
        // The mesh walls are one fix: replaced whenever their set changes
        // (which restarts the tangential history of every mesh contact).
        let now = mesh_wall_fix(scenario, plan, &enabled);
        if now != meshes_fix {
            if meshes_fix.is_some() {
                let _ = writeln!(s, "unfix {MESH_WALLS}");
            }
            if let Some(fix) = &now {
                let _ = writeln!(s, "# the mesh walls on from step {step}\n{fix}");
            }
            meshes_fix = now;
        }
    }
    let _ = writeln!(s, "run {}", scenario.run.steps - step);
    s
}

/// Parses the state dump: frames of `ITEM: TIMESTEP`, `ITEM: NUMBER OF
/// ATOMS`, `ITEM: BOX BOUNDS`, `ITEM: ATOMS id radius x y z vx vy vz omegax
/// omegay omegaz`. A frame repeated at the start of a run is kept once.
pub fn parse_dump(file: &Path, text: &str, scenario: &Scenario) -> Result<Vec<StateDump>> {
    let bad = |line: usize, message: String| {
        Error::Input(InputError::line(
            file,
            line as u64 + 1,
            message,
            "the dump is truncated or not from `talus export`: run `talus reference` again",
        ))
    };
    let lines: Vec<&str> = text.lines().collect();
    let mut dumps: Vec<StateDump> = Vec::new();
    let mut k = 0;
    let expect = |k: usize, what: &str| -> Result<()> {
        match lines.get(k) {
            Some(l) if l.starts_with(what) => Ok(()),
            Some(l) => Err(bad(k, format!("expected `{what}`, found `{l}`"))),
            None => Err(bad(k, format!("the file ends where `{what}` should be"))),
        }
    };
    let number = |k: usize| -> Result<u64> {
        let l = lines
            .get(k)
            .ok_or_else(|| bad(k, "the file ends inside a frame header".into()))?;
        l.trim()
            .parse()
            .map_err(|_| bad(k, format!("`{l}` is not a whole number")))
    };
    let n_spheres = scenario.spheres.len();
    while k < lines.len() {
        expect(k, "ITEM: TIMESTEP")?;
        let step = number(k + 1)?;
        expect(k + 2, "ITEM: NUMBER OF ATOMS")?;
        let count = number(k + 3)? as usize;
        expect(k + 4, "ITEM: BOX BOUNDS")?;
        expect(
            k + 8,
            "ITEM: ATOMS id radius x y z vx vy vz omegax omegay omegaz",
        )?;
        k += 9;
        let mut spheres = Vec::with_capacity(count);
        for row in 0..count {
            let line = k + row;
            let text = lines.get(line).ok_or_else(|| {
                bad(
                    line,
                    format!("the frame of step {step} ends after {row} of {count} atoms"),
                )
            })?;
            let fields: Vec<&str> = text.split_whitespace().collect();
            if fields.len() != 11 {
                return Err(bad(line, format!("{} fields, expected 11", fields.len())));
            }
            let id: i64 = fields[0]
                .parse()
                .map_err(|_| bad(line, format!("`{}` is not an atom id", fields[0])))?;
            let mut v = [0.0; 10];
            for (slot, f) in v.iter_mut().zip(&fields[1..]) {
                *slot = f
                    .parse()
                    .ok()
                    .filter(|x: &f64| x.is_finite())
                    .ok_or_else(|| bad(line, format!("`{f}` is not a finite number")))?;
            }
            let id = check_id(file, line as u64 + 1, id - 1, n_spheres)?;
            spheres.push((
                id,
                Sphere {
                    radius_m: v[0],
                    position_m: Vec3::new(v[1], v[2], v[3]),
                    velocity_m_s: Vec3::new(v[4], v[5], v[6]),
                    angular_velocity_rad_s: Vec3::new(v[7], v[8], v[9]),
                },
            ));
        }
        k += count;
        if dumps.last().is_some_and(|d| d.step == step) {
            continue;
        }
        dumps.push(StateDump { step, spheres });
    }
    Ok(dumps)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(step: u64, rows: &[&str]) -> String {
        format!(
            "ITEM: TIMESTEP\n{step}\nITEM: NUMBER OF ATOMS\n3\nITEM: BOX BOUNDS ff ff ff\n0 1\n0 1\n0 1\n\
             ITEM: ATOMS id radius x y z vx vy vz omegax omegay omegaz \n{}\n",
            rows.join("\n")
        )
    }

    const ROWS: [&str; 3] = [
        "1 0.002 -0.00205 0 0.03 0.5 0 0 0 0 0",
        "2 0.002 0.00205 0 0.03 -0.5 0 0 0 0 0",
        "3 0.002 0.015 0 0.0021 0 0 -1 0 0 0",
    ];

    #[test]
    fn frames_parse_with_ids_shifted_to_talus() {
        let s = crate::refcodes::reference_scenario("collision-pair");
        let text = frame(0, &ROWS) + &frame(1, &ROWS);
        let dumps = parse_dump(Path::new("dump.state"), &text, &s).unwrap();
        assert_eq!(dumps.len(), 2);
        assert_eq!(dumps[1].step, 1);
        assert_eq!(dumps[0].spheres[2].0, 2);
        assert_eq!(dumps[0].spheres[2].1.velocity_m_s.z, -1.0);
    }

    #[test]
    fn a_frame_cut_short_is_named_with_its_line() {
        let s = crate::refcodes::reference_scenario("collision-pair");
        let text = frame(0, &ROWS) + &frame(1, &ROWS[..2]);
        let e = parse_dump(Path::new("dump.state"), &text, &s)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("dump.state:24:") && e.contains("2 of 3 atoms"),
            "{e}"
        );
        let text = frame(
            0,
            &[ROWS[0], "2 0.002 0.00205 0 nan -0.5 0 0 0 0 0", ROWS[2]],
        );
        let e = parse_dump(Path::new("dump.state"), &text, &s)
            .unwrap_err()
            .to_string();
        assert!(e.contains("dump.state:11:") && e.contains("`nan`"), "{e}");
    }

    #[test]
    fn the_hopper_script_switches_the_gate_for_the_floor_at_one_second() {
        let s = crate::refcodes::reference_scenario("hopper-poly");
        let plan = Plan::new(&s, Code::Liggghts).unwrap();
        let text = script(&s, &plan);
        let order = [
            "run 50000",
            "unfix wall_4",
            "fix wall_meshes all wall/gran model hertz tangential history mesh n_meshes 1 meshes mesh_5",
            "run 50000",
        ];
        let mut at = 0;
        for piece in order {
            at += text[at..]
                .find(piece)
                .unwrap_or_else(|| panic!("`{piece}` after byte {at}:\n{text}"));
        }
        assert!(text.contains("fix mesh_5 all mesh/surface file wall_5.stl type 1"));
        // The box's floor is the removal plane.
        assert!(data_file(&s, &plan).contains("-3e-2 1.7e-1 zlo zhi"));
    }
}

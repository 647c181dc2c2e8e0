//! YADE 2023.02a: a Python script that reads the scenario's `initial.csv`,
//! and the parser of the state table it writes.
//!
//! Matching LIGGGHTS (see ../shared/FACTS.md): Hertz–Mindlin with
//! `NewtonIntegrator(damping=0)`; walls with `hertzian=True`, which makes the
//! wall's contact radius effectively infinite so R* = r, as in LIGGGHTS and
//! talus (the default R* of YADE's walls is r/2, of facets 2r/3); restitution
//! and friction per material pair via MatchMaker. YADE integrates leapfrog:
//! velocities are stored half a step behind positions, so the script starts
//! them at v(−dt/2) = v₀ − g dt/2 and writes v(t) = v(t − dt/2) + a(t) dt/2
//! with the forces of step t.

use std::fmt::Write;
use std::path::Path;

use super::script_text::{comment, python_str};
use super::state::{check_id, StateDump};
use super::{mesh, num, vec_literal, write_files, Code, Plan, WallForm};
use crate::error::{Error, InputError, Result};
use crate::physics::law::ContactLaw;
use crate::physics::sphere::Sphere;
use crate::physics::walls::Revolution;
use crate::physics::Vec3;
use crate::scenario::{Model, Scenario};

pub const SCRIPT: &str = "talus_yade.py";
pub const STATES: &str = "states.csv";
pub const STATES_HEADER: &str =
    "step,id,x_m,y_m,z_m,r_m,vx_m_s,vy_m_s,vz_m_s,wx_rad_s,wy_rad_s,wz_rad_s";

/// Writes the script, `initial.csv` and the facet tables into `dir`
/// (created only once every file is made).
pub fn export(scenario: &Scenario, dir: &Path) -> Result<()> {
    write_files(dir, &files(scenario)?)
}

/// The exported files, (name, contents), made in memory.
pub fn files(scenario: &Scenario) -> Result<Vec<(String, Vec<u8>)>> {
    let plan = Plan::new(scenario, Code::Yade)?;
    if let Model::Dem(ContactLaw::Hooke { .. }) = scenario.run.model {
        return Err(Error::Input(InputError::key(
            &scenario.path,
            "run.model.kind",
            "the YADE export has only hertz-mindlin (YADE's ViscElMat Hooke law is parameterised differently)",
            "export this scenario to liggghts, or use hertz-mindlin",
        )));
    }
    let mut files = vec![(
        "initial.csv".to_string(),
        crate::output::initial_csv_bytes(scenario),
    )];
    let mut walls = Vec::new();
    for w in &plan.walls {
        let triangles = match &w.form {
            WallForm::AxisPlane { axis, value_m } => {
                walls.push(format!(
                    "    dict(name={}, kind=\"plane\", axis={axis}, position={}, material={}, enabled={}),",
                    python_str(&w.name),
                    num(*value_m),
                    w.material_type - 1,
                    python_bool(w.enabled_at_start)
                ));
                continue;
            }
            // YADE has no cylinder wall: the same surface as facets.
            WallForm::ZCylinder {
                center_xy_m,
                radius_m,
            } => mesh::revolution(&Revolution {
                center_xy_m: *center_xy_m,
                z_bottom_m: scenario.domain.min_m.z,
                radius_bottom_m: *radius_m,
                z_top_m: scenario.domain.max_m.z,
                radius_top_m: *radius_m,
            }),
            WallForm::Mesh(t) => t.clone(),
        };
        let file = format!("wall_{}.csv", w.index);
        let mut table = String::from("x1_m,y1_m,z1_m,x2_m,y2_m,z2_m,x3_m,y3_m,z3_m\n");
        for t in &triangles {
            let row: Vec<String> = t.iter().flat_map(|v| [v.x, v.y, v.z]).map(num).collect();
            let _ = writeln!(table, "{}", row.join(","));
        }
        files.push((file.clone(), table.into_bytes()));
        walls.push(format!(
            "    dict(name={}, kind=\"facets\", file={}, material={}, enabled={}),",
            python_str(&w.name),
            python_str(&file),
            w.material_type - 1,
            python_bool(w.enabled_at_start)
        ));
    }
    files.push((
        SCRIPT.to_string(),
        script(scenario, &plan, &walls).into_bytes(),
    ));
    Ok(files)
}

fn python_bool(b: bool) -> &'static str {
    if b {
        "True"
    } else {
        "False"
    }
}

fn script(scenario: &Scenario, plan: &Plan, walls: &[String]) -> String {
    let mut materials = String::new();
    for m in &plan.materials {
        let _ = writeln!(
            materials,
            "    dict(name={}, young={}, poisson={}, density={}),",
            python_str(&m.name),
            num(m.youngs_modulus_pa),
            num(m.poisson_ratio),
            num(m.density_kg_m3)
        );
    }
    let mut rules = String::new();
    for a in 1..=plan.materials.len() {
        for b in a..=plan.materials.len() {
            let (e, mu) = plan.pair_rules(a, b);
            let _ = writeln!(
                rules,
                "    ({}, {}, {}, {}),",
                a - 1,
                b - 1,
                num(e),
                num(mu)
            );
        }
    }
    // Each sphere's material as runs of ids: (first id, count, index).
    let mut runs: Vec<(usize, usize, u8)> = Vec::new();
    for (id, &m) in scenario.sphere_materials.iter().enumerate() {
        match runs.last_mut() {
            Some(run) if run.2 == m => run.1 += 1,
            _ => runs.push((id, 1, m)),
        }
    }
    let sphere_materials: Vec<String> = runs
        .iter()
        .map(|(first, count, m)| format!("({first}, {count}, {m})"))
        .collect();
    let sphere_materials = sphere_materials.join(", ");
    let mut events = String::new();
    for e in &plan.events {
        let switches: Vec<String> = e
            .switches
            .iter()
            .map(|&(w, on)| format!("({w}, {})", python_bool(on)))
            .collect();
        let _ = writeln!(events, "    {}: [{}],", e.step, switches.join(", "));
    }
    let remove_below = scenario
        .discharge
        .map_or("None".to_string(), |d| num(d.remove_below_z_m));
    let g: Vec3 = scenario.gravity_m_s2;
    format!(
        r##"# YADE 2023.02a script written by talus from {path} ({name}).
# Do not edit: regenerate with `talus export SCENARIO --to yade`.
# Run: TALUS_EXPORT_DIR=<this folder> yade -n -x -j1 {SCRIPT}
import csv, math, os, sys, time

HERE = os.environ.get("TALUS_EXPORT_DIR", os.getcwd())
DT = {dt}
STEPS = {steps}
EVERY = {every}
GRAVITY = Vector3{gravity}
REMOVE_BELOW_Z = {remove_below}

# Index = talus material type - 1; the spheres' first, then the walls'.
MATERIALS = [
{materials}]
# Each sphere's index into MATERIALS, as runs (first id, count, index).
SPHERE_MATERIALS = [{sphere_materials}]
# (material a, material b, restitution, friction) of each pair, as talus:
# a sphere-wall contact follows the wall's material unless a pair entry
# of the scenario names the two.
PAIR_RULES = [
{rules}]
WALLS = [
{walls}
]
# step: [(wall, enabled), ...]
EVENTS = {{
{events}}}

mats = [O.materials.append(FrictMat(young=m["young"], poisson=m["poisson"], density=m["density"],
                                    frictionAngle=0.0, label=m["name"])) for m in MATERIALS]
restitution = MatchMaker(matches=[(mats[a], mats[b], e) for a, b, e, mu in PAIR_RULES])
friction = MatchMaker(matches=[(mats[a], mats[b], math.atan(mu)) for a, b, e, mu in PAIR_RULES])

def rows(name):
    with open(os.path.join(HERE, name)) as f:
        return list(csv.DictReader(line for line in f if not line.startswith("#")))

material_of = [m for first, count, m in SPHERE_MATERIALS for _ in range(count)]
spheres = []
for k, row in enumerate(rows("initial.csv")):
    if int(row["id"]) != k:
        sys.exit("initial.csv: ids must be 0, 1, 2, ... in order")
    x = Vector3(float(row["x_m"]), float(row["y_m"]), float(row["z_m"]))
    b = sphere(x, float(row["r_m"]), material=mats[material_of[k]])
    b.state.vel = Vector3(float(row["vx_m_s"]), float(row["vy_m_s"]), float(row["vz_m_s"])) - GRAVITY * (DT / 2)
    b.state.angVel = Vector3(float(row["wx_rad_s"]), float(row["wy_rad_s"]), float(row["wz_rad_s"]))
    spheres.append(O.bodies.append(b))

wall_bodies = {{}}

def add_wall(k):
    w = WALLS[k]
    mat = mats[w["material"]]
    if w["kind"] == "plane":
        wall_bodies[k] = [O.bodies.append(utils.wall(w["position"], w["axis"], sense=0, material=mat))]
    else:
        facets = []
        for r in rows(w["file"]):
            v = [Vector3(float(r["x%d_m" % i]), float(r["y%d_m" % i]), float(r["z%d_m" % i])) for i in (1, 2, 3)]
            facets.append(utils.facet(v, material=mat, fixed=True))
        wall_bodies[k] = O.bodies.append(facets)

def remove_wall(k):
    for i in wall_bodies.pop(k):
        O.bodies.erase(i)

for k, w in enumerate(WALLS):
    if w["enabled"]:
        add_wall(k)

def apply_events():
    for k, on in EVENTS.get(O.iter, []):
        if on and k not in wall_bodies:
            add_wall(k)
        elif not on and k in wall_bodies:
            remove_wall(k)

out = open(os.path.join(HERE, "{STATES}"), "w")
out.write("{STATES_HEADER}\n")
alive = list(spheres)

def observe():
    global alive
    if O.iter % EVERY:
        return
    step = O.iter
    for i in alive:
        s = O.bodies[i].state
        f, t, inertia = O.forces.f(i), O.forces.t(i), s.inertia
        v = s.vel + (f / s.mass + GRAVITY) * (DT / 2)
        w = s.angVel + Vector3(t[0] / inertia[0], t[1] / inertia[1], t[2] / inertia[2]) * (DT / 2)
        x = s.pos
        out.write("%d,%d,%r,%r,%r,%r,%r,%r,%r,%r,%r,%r\n" % (step, i, x[0], x[1], x[2], O.bodies[i].shape.radius,
                                                              v[0], v[1], v[2], w[0], w[1], w[2]))
    if REMOVE_BELOW_Z is not None:
        gone = [i for i in alive if O.bodies[i].state.pos[2] < REMOVE_BELOW_Z]
        for i in gone:
            O.bodies.erase(i)
        alive = [i for i in alive if i not in set(gone)]
    print("talus-step %d" % step, flush=True)

O.dt = DT
O.engines = [
    PyRunner(command="apply_events()", iterPeriod=1, initRun=True),
    ForceResetter(),
    InsertionSortCollider([Bo1_Sphere_Aabb(), Bo1_Wall_Aabb(), Bo1_Facet_Aabb()]),
    InteractionLoop(
        [Ig2_Sphere_Sphere_ScGeom(), Ig2_Wall_Sphere_ScGeom(hertzian=True), Ig2_Facet_Sphere_ScGeom(hertzian=True)],
        [Ip2_FrictMat_FrictMat_MindlinPhys(en=restitution, frictAngle=friction)],
        [Law2_ScGeom_MindlinPhys_Mindlin()],
    ),
    # After the forces of step t, before the integrator moves on: the state at t.
    PyRunner(command="observe()", iterPeriod=1, initRun=True),
    NewtonIntegrator(damping=0.0, gravity=GRAVITY),
]
started = time.time()
O.run(STEPS + 1, True)
print("talus-loop-time %r" % (time.time() - started), flush=True)
out.close()
print("talus-done", flush=True)
"##,
        path = comment(&scenario.path.display().to_string()),
        name = comment(&scenario.name),
        dt = num(scenario.run.dt_s),
        steps = scenario.run.steps,
        every = plan.dump_every_steps,
        gravity = vec_literal(&g),
        walls = walls.join("\n"),
    )
}

/// Parses the state table the script writes.
pub fn parse_states(file: &Path, text: &str, scenario: &Scenario) -> Result<Vec<StateDump>> {
    let bad = |line: usize, message: String| {
        Error::Input(InputError::line(
            file,
            line as u64,
            message,
            "the table is truncated or not from `talus export`: run `talus reference` again",
        ))
    };
    let mut lines = text.lines().enumerate().map(|(k, l)| (k + 1, l));
    match lines.next() {
        Some((_, h)) if h == STATES_HEADER => {}
        Some((k, h)) => return Err(bad(k, format!("header `{h}`, expected `{STATES_HEADER}`"))),
        None => return Err(bad(1, "the file is empty".into())),
    }
    if !text.ends_with('\n') {
        return Err(bad(text.lines().count(), "the last line is cut off".into()));
    }
    let n = scenario.spheres.len();
    let mut dumps: Vec<StateDump> = Vec::new();
    for (k, line) in lines {
        let fields: Vec<&str> = line.split(',').collect();
        if fields.len() != 12 {
            return Err(bad(k, format!("{} fields, expected 12", fields.len())));
        }
        let step: u64 = fields[0]
            .parse()
            .map_err(|_| bad(k, format!("step `{}` is not a whole number", fields[0])))?;
        let id: i64 = fields[1]
            .parse()
            .map_err(|_| bad(k, format!("id `{}` is not a whole number", fields[1])))?;
        let id = check_id(file, k as u64, id, n)?;
        let mut v = [0.0; 10];
        for (slot, f) in v.iter_mut().zip(&fields[2..]) {
            *slot = f
                .parse()
                .ok()
                .filter(|x: &f64| x.is_finite())
                .ok_or_else(|| bad(k, format!("`{f}` is not a finite number")))?;
        }
        let sphere = Sphere {
            position_m: Vec3::new(v[0], v[1], v[2]),
            radius_m: v[3],
            velocity_m_s: Vec3::new(v[4], v[5], v[6]),
            angular_velocity_rad_s: Vec3::new(v[7], v[8], v[9]),
        };
        match dumps.last_mut() {
            Some(d) if d.step == step => d.spheres.push((id, sphere)),
            Some(d) if d.step > step => {
                return Err(bad(k, format!("step {step} after step {}", d.step)))
            }
            _ => dumps.push(StateDump {
                step,
                spheres: vec![(id, sphere)],
            }),
        }
    }
    Ok(dumps)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_group_by_step_and_a_cut_line_is_refused() {
        let s = crate::refcodes::reference_scenario("collision-pair");
        let row = |step: u32, id: u32| {
            format!("{step},{id},0.0,0.0,0.03,0.002,0.5,0.0,0.0,0.0,0.0,0.0\n")
        };
        let text = format!("{STATES_HEADER}\n{}{}{}", row(0, 0), row(0, 1), row(1, 0));
        let dumps = parse_states(Path::new("states.csv"), &text, &s).unwrap();
        assert_eq!(dumps.len(), 2);
        assert_eq!(dumps[0].spheres.len(), 2);
        let cut = &text[..text.len() - 5];
        let e = parse_states(Path::new("states.csv"), cut, &s)
            .unwrap_err()
            .to_string();
        assert!(e.contains("states.csv:4:") && e.contains("cut off"), "{e}");
        let wrong_id = format!("{STATES_HEADER}\n{}", row(0, 7));
        let e = parse_states(Path::new("states.csv"), &wrong_id, &s)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("states.csv:2:") && e.contains("sphere id 7"),
            "{e}"
        );
    }
}

//! What `talus run` writes, read back and checked against ballistics: three
//! spheres that never touch anything fly under gravity through a domain
//! without walls. Velocity Verlet is exact for a constant force, so every
//! sample of `trajectories.csv`, every snapshot (CSV and VTK) and the final
//! state must hold x₀ + v₀ t + ½ g t²; two spheres leave the domain at
//! times known in closed form, and `series.csv`'s `n_lost` and `n_spheres`
//! must count them from the first sample after they leave. On the CPU
//! engine and (when there is an adapter) the GPU engine, through the CLI.

mod common;

use std::path::Path;
use std::process::Command;

const G: f64 = 9.81;
const DT: f64 = 1.0e-4;
const SAMPLE: f64 = 1.0e-3;
/// The domain is x, y in [−0.05, 0.05], z in [0, 0.2].
const HALF_WIDTH: f64 = 0.05;

/// (id, x₀, v₀) of the three spheres (r = 2 mm).
fn launches() -> [(usize, [f64; 3], [f64; 3]); 3] {
    [
        // Stays inside for the whole 0.1 s: up 0.1 m/s of x, 0.5 m/s of z.
        (0, [0.0, 0.0, 0.05], [0.1, 0.0, 0.5]),
        // Leaves through +x at t = 0.04 / 1.0 = 0.04 s.
        (1, [0.01, 0.02, 0.1], [1.0, 0.0, 0.0]),
        // Leaves through −y at t = 0.04 / 0.65 = 0.0615 s.
        (2, [-0.02, -0.01, 0.1], [0.0, -0.65, 0.0]),
    ]
}

fn ballistic(x0: [f64; 3], v0: [f64; 3], t: f64) -> ([f64; 3], [f64; 3]) {
    let g = [0.0, 0.0, -G];
    (
        std::array::from_fn(|k| x0[k] + v0[k] * t + 0.5 * g[k] * t * t),
        std::array::from_fn(|k| v0[k] + g[k] * t),
    )
}

/// When sphere `id` leaves the domain (its centre crosses a face), if it
/// does within the run.
fn exit_time(id: usize) -> Option<f64> {
    let (_, x0, v0) = launches()[id];
    match id {
        1 => Some((HALF_WIDTH - x0[0]) / v0[0]),
        2 => Some((x0[1] + HALF_WIDTH) / -v0[1]),
        _ => None,
    }
}

fn write_scenario(dir: &Path) -> std::path::PathBuf {
    let mut rows = String::from("id,x_m,y_m,z_m,r_m,vx_m_s,vy_m_s,vz_m_s\n");
    for (id, x, v) in launches() {
        rows += &format!(
            "{id},{},{},{},0.002,{},{},{}\n",
            x[0], x[1], x[2], v[0], v[1], v[2]
        );
    }
    std::fs::write(dir.join("spheres.csv"), rows).unwrap();
    let path = dir.join("ballistics.toml");
    std::fs::write(
        &path,
        format!(
            r#"name = "ballistics"
gravity_m_s2 = [0.0, 0.0, -{G}]
[domain]
min_m = [-{HALF_WIDTH}, -{HALF_WIDTH}, 0.0]
max_m = [{HALF_WIDTH}, {HALF_WIDTH}, 0.2]
{material}[particles]
material = "standard"
file = "spheres.csv"
[run]
dt_s = {DT}
duration_s = 0.1
[run.model]
kind = "hertz-mindlin"
[output]
sample_interval_s = {SAMPLE}
snapshot_times_s = [0.05]
trajectory_ids = [0, 1]
"#,
            material = common::standard_material(0.5, 0.5)
        ),
    )
    .unwrap();
    path
}

fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let mut reader = csv::Reader::from_path(path).unwrap();
    let header = reader.headers().unwrap().iter().map(String::from).collect();
    let rows = reader
        .records()
        .map(|r| r.unwrap().iter().map(|v| v.parse().unwrap()).collect())
        .collect();
    (header, rows)
}

fn column(header: &[String], name: &str) -> usize {
    header
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column {name} in {header:?}"))
}

/// Checks a sphere table (final.csv, a snapshot's CSV) at time t: present
/// exactly the spheres still inside, each where ballistics puts it.
fn check_spheres_at(path: &Path, t: f64, tolerance_m: f64) {
    let (header, rows) = read_csv(path);
    let [id, x, vx] = ["id", "x_m", "vx_m_s"].map(|c| column(&header, c));
    let ids: Vec<usize> = rows.iter().map(|r| r[id] as usize).collect();
    let inside: Vec<usize> = (0..3)
        .filter(|&i| exit_time(i).is_none_or(|e| e > t))
        .collect();
    assert_eq!(
        ids,
        inside,
        "{}: spheres present at t = {t}",
        path.display()
    );
    for row in &rows {
        let (_, x0, v0) = launches()[row[id] as usize];
        let (xt, vt) = ballistic(x0, v0, t);
        for k in 0..3 {
            assert!(
                (row[x + k] - xt[k]).abs() < tolerance_m,
                "{}: sphere {} coordinate {k} {} against {}",
                path.display(),
                row[id],
                row[x + k],
                xt[k]
            );
            assert!(
                (row[vx + k] - vt[k]).abs() < tolerance_m / DT,
                "{}: sphere {} velocity {k} {} against {}",
                path.display(),
                row[id],
                row[vx + k],
                vt[k]
            );
        }
    }
}

/// The POINTS block of a legacy VTK file.
fn vtk_points(path: &Path) -> Vec<[f64; 3]> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines().skip_while(|l| !l.starts_with("POINTS "));
    let n: usize = lines
        .next()
        .unwrap()
        .split_whitespace()
        .nth(1)
        .unwrap()
        .parse()
        .unwrap();
    lines
        .take(n)
        .map(|l| {
            let v: Vec<f64> = l.split_whitespace().map(|x| x.parse().unwrap()).collect();
            [v[0], v[1], v[2]]
        })
        .collect()
}

fn check_run(engine: &str, tolerance_m: f64) {
    let dir = tempfile::tempdir().unwrap();
    let scenario = write_scenario(dir.path());
    let out = dir.path().join("out");
    let status = Command::new(common::talus_bin())
        .args(["run", "--engine", engine, "--out"])
        .arg(&out)
        .arg(&scenario)
        .status()
        .unwrap();
    assert!(status.success(), "{engine}: talus run failed");

    // trajectories.csv: both tracked spheres at every sample while inside.
    let (header, rows) = read_csv(&out.join("trajectories.csv"));
    let [t, id, x, vx] = ["t_s", "id", "x_m", "vx_m_s"].map(|c| column(&header, c));
    let samples = (0.1 / SAMPLE).round() as usize + 1;
    let expected_rows = samples + (0.04 / SAMPLE).round() as usize;
    assert!(
        rows.len().abs_diff(expected_rows) <= 1,
        "{engine}: {} trajectory rows, about {expected_rows} expected",
        rows.len()
    );
    for row in &rows {
        let (_, x0, v0) = launches()[row[id] as usize];
        let (xt, vt) = ballistic(x0, v0, row[t]);
        for k in 0..3 {
            assert!(
                (row[x + k] - xt[k]).abs() < tolerance_m,
                "{engine}: t = {} sphere {} coordinate {k}: {} against {}",
                row[t],
                row[id],
                row[x + k],
                xt[k]
            );
            assert!(
                (row[vx + k] - vt[k]).abs() < tolerance_m / DT,
                "{engine}: t = {} sphere {} velocity {k}: {} against {}",
                row[t],
                row[id],
                row[vx + k],
                vt[k]
            );
        }
    }
    // Sphere 0 is sampled all along, every SAMPLE seconds from 0.
    let times: Vec<f64> = rows.iter().filter(|r| r[id] == 0.0).map(|r| r[t]).collect();
    assert_eq!(times.len(), samples, "{engine}: samples of sphere 0");
    for (i, t) in times.iter().enumerate() {
        assert!(
            (t - i as f64 * SAMPLE).abs() < 1e-9,
            "{engine}: sample {i} at {t}"
        );
    }

    // series.csv: the lost count steps up at the first sample after each
    // exit (a step's removal can lag its crossing by one step).
    let (header, series) = read_csv(&out.join("series.csv"));
    let [t, lost, present] = ["t_s", "n_lost", "n_spheres"].map(|c| column(&header, c));
    for row in &series {
        let gone_by = |within: f64| {
            (0..3)
                .filter(|&i| exit_time(i).is_some_and(|e| e <= row[t] - within))
                .count() as f64
        };
        let (surely, maybe) = (gone_by(DT), gone_by(-DT));
        assert!(
            row[lost] >= surely && row[lost] <= maybe,
            "{engine}: t = {}: n_lost {} (expected {surely}..={maybe})",
            row[t],
            row[lost]
        );
        assert_eq!(row[present], 3.0 - row[lost], "{engine}: t = {}", row[t]);
    }
    assert_eq!(series.last().unwrap()[lost], 2.0, "{engine}: final n_lost");

    // The snapshot at 0.05 s (sphere 1 gone, 2 not yet) and the final state
    // (both gone), in CSV and VTK alike.
    let snapshot = out.join("snapshots").join("t_0.050000s.csv");
    check_spheres_at(&snapshot, 0.05, tolerance_m);
    check_spheres_at(&out.join("final.csv"), 0.1, tolerance_m);
    for (csv_file, vtk_file) in [
        (snapshot.clone(), snapshot.with_extension("vtk")),
        (out.join("final.csv"), out.join("final.vtk")),
    ] {
        let (header, rows) = read_csv(&csv_file);
        let x = column(&header, "x_m");
        let points = vtk_points(&vtk_file);
        assert_eq!(points.len(), rows.len(), "{}", vtk_file.display());
        for (p, row) in points.iter().zip(&rows) {
            for k in 0..3 {
                assert!(
                    (p[k] - row[x + k]).abs() <= 1e-12 * (1.0 + p[k].abs()),
                    "{}: {p:?} against the CSV's {:?}",
                    vtk_file.display(),
                    &row[x..x + 3]
                );
            }
        }
    }
}

#[test]
fn cpu_outputs_hold_the_ballistic_trajectories_and_count_the_lost() {
    // f64: rounding only.
    check_run("cpu", 1e-9);
}

#[test]
fn gpu_outputs_hold_the_ballistic_trajectories_and_count_the_lost() {
    if common::gpu().is_none() {
        return;
    }
    // f32 positions of order 0.1 m, anchored to cells: a few ulp.
    check_run("gpu", 2e-6);
}

//! The bench's table: CSV with every number in full, Markdown rounded for
//! reading, one table per regime.

use std::fmt::Write as _;

use super::{BenchRow, Regime, LIGGGHTS_SETTINGS, SETTLE_STEPS};

/// A row's cells, numbers in full (`precise`) or rounded for reading.
fn cells(r: &BenchRow, precise: bool) -> [String; 16] {
    let full_or = |x: f64, rounded: String| if precise { x.to_string() } else { rounded };
    let optional = |x: Option<f64>, digits: usize| match x {
        Some(x) => full_or(x, format!("{x:.digits$}")),
        None if precise => String::new(),
        None => "–".to_string(),
    };
    let psd = format!("{:?}", r.psd);
    [
        r.engine.clone(),
        r.configuration.clone(),
        r.regime.name().to_string(),
        r.n.to_string(),
        if precise { psd.to_lowercase() } else { psd },
        r.grid.clone(),
        r.steps.to_string(),
        full_or(r.wall_time_s, format!("{:.2}", r.wall_time_s)),
        full_or(
            r.sphere_steps_per_s,
            format!("{:.3e}", r.sphere_steps_per_s),
        ),
        full_or(
            r.contacts_per_sphere,
            format!("{:.2}", r.contacts_per_sphere),
        ),
        optional(r.bytes_per_sphere.map(|b| b as f64), 0),
        optional(r.ratio_to_liggghts, 2),
        optional(r.ratio_to_liggghts_np2, 2),
        optional(r.peak_rss_mb, 0),
        r.runs.to_string(),
        full_or(
            r.wall_time_slowest_s,
            format!("{:.2}", r.wall_time_slowest_s),
        ),
    ]
}

pub const CSV_HEADER: [&str; 16] = [
    "engine",
    "configuration",
    "regime",
    "n_spheres",
    "psd",
    "grid",
    "steps",
    "wall_time_s",
    "sphere_steps_per_s",
    "contacts_per_sphere",
    "bytes_per_sphere",
    "ratio_to_liggghts_serial",
    "ratio_to_liggghts_np2",
    "peak_rss_MB",
    "runs",
    "wall_time_slowest_s",
];

/// The rows as CSV (quoted where a cell needs it).
pub fn csv(rows: &[BenchRow]) -> String {
    let mut w = csv::Writer::from_writer(Vec::new());
    let written: csv::Result<()> = (|| {
        w.write_record(CSV_HEADER)?;
        for r in rows {
            w.write_record(cells(r, true))?;
        }
        w.flush()?;
        Ok(())
    })();
    written.expect("writing to memory does not fail");
    String::from_utf8(w.into_inner().expect("flushed")).expect("the cells are UTF-8")
}

/// One table per regime present, in the rows' order, then how the
/// reference codes were configured.
pub fn markdown(rows: &[BenchRow]) -> String {
    let mut out = String::new();
    let mut regimes: Vec<Regime> = rows.iter().map(|r| r.regime).collect();
    regimes.dedup();
    for regime in regimes {
        let _ = writeln!(out, "### {}: {}\n", regime.name(), regime.about());
        out.push_str(
            "| engine | configuration | regime | N | PSD | grid | steps | wall time (s) | sphere-steps/s | contacts/sphere | bytes/sphere | × LIGGGHTS serial | × LIGGGHTS -np 2 | peak RSS (MB) | runs | slowest (s) |\n|---|---|---|---:|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n",
        );
        for r in rows.iter().filter(|r| r.regime == regime) {
            let _ = writeln!(out, "| {} |", cells(r, false).join(" | "));
        }
        out.push('\n');
    }
    if rows.iter().any(|r| r.regime != Regime::Pour) {
        let _ = writeln!(
            out,
            "Dense and discharge start from the pour's state after {SETTLE_STEPS} steps (cached), velocities kept; tangential springs start at zero in every code."
        );
    }
    if rows.iter().any(|r| r.engine.starts_with("liggghts")) {
        let _ = writeln!(out, "{LIGGGHTS_SETTINGS}.");
    }
    if rows.iter().any(|r| r.engine.starts_with("yade")) {
        let _ = writeln!(
            out,
            "YADE: `-j` OpenMP threads as stated, InsertionSortCollider at its default Verlet distance (half the smallest radius)."
        );
    }
    out
}

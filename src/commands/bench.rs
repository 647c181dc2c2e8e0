//! `talus bench`: the pour timed in each engine and reference code, the table
//! and plot written.

use std::path::Path;

use anyhow::{Context, Result};

use talus::bench::{self as benchmark, BenchEngine};
use talus::engine::gpu::context::GpuContext;
use talus::refcodes::{reference as stored, Code};

pub(crate) fn bench(plan: &benchmark::BenchPlan, out: Option<&Path>) -> Result<()> {
    if let Some(n) = plan.sizes.iter().find(|&&n| n == 0) {
        anyhow::bail!("--n {n}: a bench needs at least one sphere (fix: give counts >= 1, e.g. --n 1000,8000)");
    }
    if plan.steps == 0 {
        anyhow::bail!(
            "--steps 0: nothing would be timed (fix: give at least 1 step, e.g. --steps 2000)"
        );
    }
    if let Some(dir) = out.filter(|d| d.exists() && !d.is_dir()) {
        anyhow::bail!(
            "--out {}: is a file (fix: give a folder path)",
            dir.display()
        );
    }
    if let Some(skin) = plan.skin_per_max_radius {
        if !(skin.is_finite() && skin >= 0.0) {
            anyhow::bail!("--skin {skin}: give a fraction of the largest radius >= 0, e.g. 0.25");
        }
    }
    for &engine in &plan.engines {
        match engine {
            BenchEngine::Liggghts => drop(stored::locate(Code::Liggghts)?),
            BenchEngine::Yade => drop(stored::locate(Code::Yade)?),
            BenchEngine::Gpu => eprintln!("talus: GPU adapter {}", GpuContext::new()?.describe()),
            BenchEngine::Cpu => {}
        }
    }
    if plan.bed_cache.exists() && !plan.bed_cache.is_dir() {
        anyhow::bail!(
            "--beds {}: is a file (fix: give a folder path)",
            plan.bed_cache.display()
        );
    }
    let work = tempfile::tempdir().context("cannot make a temporary folder")?;
    let rows = benchmark::run(plan, work.path(), &|line| eprintln!("talus bench: {line}"))?;
    let table = benchmark::markdown(&rows);
    print!("{table}");
    if let Some(dir) = out {
        std::fs::create_dir_all(dir).map_err(|e| talus::error::Error::io(dir, e))?;
        let csv = benchmark::csv(&rows);
        talus::io::write_atomically(&dir.join("bench.csv"), |w| {
            std::io::Write::write_all(w, csv.as_bytes())
        })?;
        talus::io::write_atomically(&dir.join("bench.md"), |w| {
            std::io::Write::write_all(w, table.as_bytes())
        })?;
        let mut names: Vec<String> = rows.iter().map(curve_name).collect();
        names.sort();
        names.dedup();
        let curves = names
            .iter()
            .map(|name| {
                talus::report::plots::Curve::line(
                    name.clone(),
                    rows.iter()
                        .filter(|r| &curve_name(r) == name)
                        .map(|r| (r.n as f64, r.sphere_steps_per_s))
                        .collect(),
                )
            })
            .collect();
        talus::report::plots::line_plot(
            &dir.join("throughput.png"),
            &talus::report::plots::LinePlot {
                title: &format!("throughput over {} steps", plan.steps),
                x_label: "spheres N",
                y_label: "sphere-steps per second",
                log_y: true,
                curves,
                band: None,
                markers: true,
            },
        )?;
        println!(
            "talus bench: wrote {}/{{bench.csv, bench.md, throughput.png}}",
            dir.display()
        );
    }
    Ok(())
}

/// A curve of the throughput plot: one engine as configured, in one regime.
fn curve_name(r: &benchmark::BenchRow) -> String {
    let configuration = if r.configuration == "-" {
        String::new()
    } else {
        format!(" ({})", r.configuration)
    };
    format!(
        "{} {}{configuration} {:?} {}",
        r.regime.name(),
        r.engine,
        r.psd,
        r.grid
    )
}

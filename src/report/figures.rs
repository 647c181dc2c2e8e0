//! The report's figures: each case's curves and final beds, each ensemble
//! metric's realizations, and the history's trends, drawn with `plots`.

use std::path::Path;

use super::plots::{self, Curve, LinePlot};
use crate::error::Result;
use crate::metrics::bed::SamplingBox;
use crate::metrics::contacts::Contacts;
use crate::metrics::{bed, discharge, energy, impact};
use crate::physics::sphere::Sphere;
use crate::physics::walls::{Hole, WallGeometry};
use crate::physics::Vec3;
use crate::record::RunRecord;
use crate::scenario::Scenario;

/// The slabs of the report's φ(z): 1 mm, under half a diameter of the
/// stored cases' spheres, so the layering at the floor shows.
const PROFILE_SLAB_M: f64 = 0.001;
use crate::validate::case_metrics::{final_walls, Metric};
use crate::validate::curves::CurveKind;
use crate::validate::history::History;
use crate::validate::{CaseRuns, Summary, Verdict};

/// Per ensemble metric of `case`: each realization's value, per code, as
/// a strip (talus at x = 1, LIGGGHTS at 2, YADE at 3), with each code's mean
/// as a line across its strip.
pub(super) fn ensemble_plots(
    dir: &Path,
    summary: &Summary,
    case: &str,
) -> Result<Vec<(String, String)>> {
    let mut images = Vec::new();
    for r in summary.results.iter().filter(|r| r.case == case) {
        let (Some(values), Some(test)) = (&r.realizations, &r.ensemble) else {
            continue;
        };
        let strip = |x: f64, v: &[f64]| -> Vec<(f64, f64)> {
            let n = v.len().max(1) as f64;
            v.iter()
                .enumerate()
                .map(|(k, &y)| (x - 0.2 + 0.4 * (k as f64 + 0.5) / n, y))
                .collect()
        };
        let mean_line = |x: f64, v: &[f64]| -> Vec<(f64, f64)> {
            let m = v.iter().sum::<f64>() / v.len().max(1) as f64;
            vec![(x - 0.3, m), (x + 0.3, m)]
        };
        let talus = summary.engine.clone();
        let mut curves = Vec::new();
        for (x, name, v) in [
            (1.0, talus.as_str(), &values.talus),
            (2.0, "liggghts", &values.liggghts),
            (3.0, "yade", &values.yade),
        ] {
            curves.push(Curve::line(
                format!("{name} ({} runs)", v.len()),
                strip(x, v),
            ));
            curves.push(Curve::line(format!("{name} mean"), mean_line(x, v)));
        }
        let file = format!("{case}-{}-realizations.svg", r.metric);
        let title = format!(
            "{case}: {} per realization — {} (s = {:.2}, critical {:.2})",
            r.metric,
            if r.verdict == Verdict::Pass {
                "pass"
            } else {
                "FAIL"
            },
            test.binding.statistic,
            test.binding.critical
        );
        plots::strip_plot(
            &dir.join(&file),
            &plots::StripPlot {
                title: &title,
                y_label: &format!("{} [{}]", r.metric, r.unit),
                log_y: test.log_scale,
                curves,
                labels: [talus.as_str(), "LIGGGHTS", "YADE"],
            },
        )?;
        images.push((
            file,
            format!(
                "{case}: {} in each realization of talus, LIGGGHTS and YADE, with the means",
                r.metric
            ),
        ));
    }
    Ok(images)
}

fn spheres_of(record: &RunRecord) -> Vec<Sphere> {
    record.final_state.spheres.iter().map(|(_, s)| *s).collect()
}

/// The plots of one case: (file name, caption).
pub(super) fn case_plots(dir: &Path, run: &CaseRuns) -> Result<Vec<(String, String)>> {
    let case = &run.case;
    let mut images = Vec::new();
    let mut emit =
        |name: &str, caption: String, draw: &dyn Fn(&Path) -> Result<()>| -> Result<()> {
            let file = format!("{case}_{name}.svg");
            draw(&dir.join(&file))?;
            images.push((file, caption));
            Ok(())
        };
    let curves = |f: &dyn Fn(&RunRecord) -> Vec<(f64, f64)>| -> Vec<Curve> {
        run.records
            .iter()
            .map(|(name, r)| Curve::line(name.clone(), f(r)))
            .collect()
    };
    // An engine with an ensemble is drawn as its mean and band, not as its
    // first realization.
    let banded = |kind: CurveKind, single: Vec<Curve>| -> Vec<Curve> {
        single
            .into_iter()
            .map(|c| {
                match run
                    .bands
                    .iter()
                    .find(|b| b.kind == kind && b.engine == c.name)
                {
                    Some(b) => Curve {
                        name: format!("{} mean ± σ of {} runs", b.engine, b.realizations),
                        points: b.points.iter().map(|p| (p.x, p.mean)).collect(),
                        spread: b.points.iter().map(|p| (p.x, p.lo, p.hi)).collect(),
                    },
                    None => c,
                }
            })
            .collect()
    };
    emit(
        "kinetic_energy",
        format!("{case}: kinetic energy against time, every engine"),
        &|p| {
            plots::line_plot(
                p,
                &LinePlot {
                    title: &format!("{case}: kinetic energy"),
                    x_label: "t (s)",
                    y_label: "kinetic energy (J)",
                    log_y: true,
                    curves: banded(
                        CurveKind::KineticEnergy,
                        curves(&|r| {
                            r.samples
                                .iter()
                                .map(|s| (s.t_s, s.kinetic_energy_j()))
                                .collect()
                        }),
                    ),
                    band: None,
                    markers: false,
                },
            )
        },
    )?;
    let metrics: Vec<Metric> = run.thresholds.metrics.iter().map(|(m, _)| *m).collect();
    if metrics.contains(&Metric::EnergyDrift) {
        emit(
            "energy_drift",
            format!("{case}: relative total-energy drift against time"),
            &|p| {
                plots::line_plot(
                    p,
                    &LinePlot {
                        title: &format!("{case}: (E(t) − E(0)) / E(0)"),
                        x_label: "t (s)",
                        y_label: "relative energy drift",
                        log_y: false,
                        curves: curves(&|r| energy::relative_drift_series(&r.samples)),
                        band: None,
                        markers: false,
                    },
                )
            },
        )?;
    }
    if let Some((min_m, max_m)) = run.thresholds.sampling_box {
        let sampling = SamplingBox { min_m, max_m };
        let walls = final_walls(&run.scenario);
        let beds: Vec<(String, bed::BedStatistics, Vec<f64>)> = run
            .records
            .iter()
            .map(|(name, r)| {
                let s = spheres_of(r);
                let c = Contacts::find(&s, &walls);
                let overlaps = c.pairs.iter().map(|p| p.overlap_m / p.r_eff_m).collect();
                // φ(z) from the floor (the lowest sphere's bottom) to the
                // surface, in 1 mm slabs: the layering at the floor shows.
                let floor_z = s
                    .iter()
                    .map(|s| s.position_m.z - s.radius_m)
                    .fold(sampling.min_m.z, f64::min);
                let column = SamplingBox {
                    min_m: Vec3::new(sampling.min_m.x, sampling.min_m.y, floor_z),
                    max_m: sampling.max_m,
                };
                (
                    name.clone(),
                    bed::bed_statistics(&s, &c, &column, PROFILE_SLAB_M),
                    overlaps,
                )
            })
            .collect();
        emit(
            "phi_profile",
            format!(
                "{case}: packing fraction in {:.0} mm slabs from the floor up, over the sampling box's x–y extent",
                PROFILE_SLAB_M * 1e3
            ),
            &|p| {
                plots::line_plot(
                    p,
                    &LinePlot {
                        title: &format!("{case}: φ(z)"),
                        x_label: "z (m)",
                        y_label: "packing fraction φ",
                        log_y: false,
                        curves: banded(
                            CurveKind::PhiProfile,
                            beds.iter()
                                .map(|(name, b, _)| Curve::line(name.clone(), b.profile.clone()))
                                .collect(),
                        ),
                        band: None,
                        markers: false,
                    },
                )
            },
        )?;
        emit(
            "overlaps",
            format!("{case}: distribution of δ/R* over sphere–sphere contacts"),
            &|p| {
                let samples: Vec<(String, Vec<f64>)> = beds
                    .iter()
                    .map(|(n, _, o)| (n.clone(), o.clone()))
                    .collect();
                plots::histogram(p, &format!("{case}: overlaps δ/R*"), "δ/R*", &samples, 40)
            },
        )?;
    }
    if let Some(outlet) = run.scenario.discharge.and_then(|_| outlet(&run.scenario)) {
        let first = &run.records[0].1;
        let spheres = &run.scenario.spheres;
        let mean_d = 2.0 * spheres.iter().map(|s| s.radius_m).sum::<f64>() / spheres.len() as f64;
        // The solid density, volume-weighted over the spheres' materials.
        let sc = &run.scenario;
        let volume = |id: usize| sc.spheres[id].radius_m.powi(3);
        let rho = (0..spheres.len())
            .map(|id| volume(id) * sc.material_of(id).density_kg_m3)
            .sum::<f64>()
            / (0..spheres.len()).map(volume).sum::<f64>();
        // Bulk density: the talus bed's packing fraction before the gate opens
        // is not stored, so the random-close-packing value 0.6 is used.
        let (diameter, factor, about) = match outlet {
            Outlet::Plate { hydraulic_m } => (
                hydraulic_m,
                1.0,
                format!("Beverloo W = C ρ_b √g (D − k d)^2.5, C = 0.58, k = 1.5, D = {:.1} mm (the hole's hydraulic diameter)", hydraulic_m * 1e3),
            ),
            Outlet::Cone { diameter_m, half_angle_rad } => {
                let factor = rose_tanaka(half_angle_rad);
                (
                    diameter_m,
                    factor,
                    format!(
                        "Beverloo for a cone hopper, W = C ρ_b √g (D − k d)^2.5 F(θ), C = 0.58, k = 1.5, D = {:.1} mm (the outlet), Rose & Tanaka's F = (tan θ tan φ_d)^−0.35 = {factor:.2} at the half-angle θ = {:.1}° with φ_d = 45° (assumed)",
                        diameter_m * 1e3,
                        half_angle_rad.to_degrees()
                    ),
                )
            }
        };
        let correlation = factor
            * discharge::beverloo_kg_s(
                0.6 * rho,
                run.scenario.gravity_m_s2.norm(),
                diameter,
                mean_d,
            );
        let fit = discharge::flow_rate(&first.samples);
        emit(
            "discharge",
            format!(
                "{case}: discharged mass against time; {about}, ρ_b = 0.6 ρ: {correlation:.4} kg/s"
            ),
            &|p| {
                let mut c = banded(
                    CurveKind::DischargedMass,
                    curves(&|r| r.samples.iter().map(|s| (s.t_s, s.discharged_kg)).collect()),
                );
                if let Some(f) = fit {
                    let (t0, t1) = f.window_s;
                    let m0 = f.rate_kg_s * t0 + f.intercept_kg;
                    c.push(Curve::line(
                        "Beverloo",
                        vec![(t0, m0), (t1, m0 + correlation * (t1 - t0))],
                    ));
                }
                plots::line_plot(
                    p,
                    &LinePlot {
                        title: &format!("{case}: discharged mass"),
                        x_label: "t (s)",
                        y_label: "discharged mass (kg)",
                        log_y: false,
                        curves: c,
                        band: None,
                        markers: false,
                    },
                )
            },
        )?;
    }
    if metrics.contains(&Metric::ContactTimeWall) {
        let s = &run.scenario;
        let r = s.spheres.get(2).map_or(0.0, |x| x.radius_m);
        let mass = if s.spheres.len() > 2 {
            s.mass_kg(2)
        } else {
            0.0
        };
        // Sphere 2's contact with the floor: the first wall facing up.
        let e_star = s
            .walls
            .iter()
            .find(|w| matches!(w.geometry, crate::physics::walls::WallGeometry::HalfSpace { normal, .. } if normal.z > 0.5))
            .zip(s.sphere_materials.get(2))
            .map_or(f64::NAN, |(w, &m)| w.pairs[m as usize].effective_youngs_pa);
        emit("impact_force", format!("{case}: sphere 2 on the floor: contact force (m dv/dt) against overlap, and Hertz F = 4/3 E* √r δ^1.5"), &|p| {
            let mut c = curves(&|rec| wall_force_overlap(rec, mass));
            let peak = c.iter().flat_map(|c| c.points.iter().map(|p| p.0)).fold(0.0, f64::max);
            c.push(Curve::line(
                "Hertz",
                (0..=50)
                    .map(|k| {
                        let d = peak * k as f64 / 50.0;
                        (d, 4.0 / 3.0 * e_star * r.sqrt() * d.powf(1.5))
                    })
                    .collect(),
            ));
            plots::line_plot(
                p,
                &LinePlot {
                    title: &format!("{case}: impact force against overlap"),
                    x_label: "overlap δ (m)",
                    y_label: "force (N)",
                    log_y: false,
                    curves: c,
                    band: None,
                    markers: false,
                },
            )
        })?;
    }
    Ok(images)
}

/// (δ, F) of sphere 2's floor contact, F = m dv_z/dt by central differences.
fn wall_force_overlap(record: &RunRecord, mass: f64) -> Vec<(f64, f64)> {
    let p: Vec<(f64, &Sphere)> = record
        .trajectories
        .iter()
        .filter(|t| t.id == 2)
        .map(|t| (t.t_s, &t.sphere))
        .collect();
    (1..p.len().saturating_sub(1))
        .filter_map(|k| {
            let overlap = impact::floor_overlap(&[p[k].1]);
            let dv = p[k + 1].1.velocity_m_s.z - p[k - 1].1.velocity_m_s.z;
            let dt = p[k + 1].0 - p[k - 1].0;
            (overlap > 0.0 && dt > 0.0).then_some((overlap, mass * dv / dt))
        })
        .collect()
}

/// 4A/P of the first orifice that is switched on at the end.
/// Where a discharging case's spheres leave.
#[derive(Clone, Copy)]
enum Outlet {
    /// A hole in a plate.
    Plate { hydraulic_m: f64 },
    /// The bottom of a cone hopper (a wall narrower at its bottom).
    Cone {
        diameter_m: f64,
        half_angle_rad: f64,
    },
}

/// The outlet of the walls on at the end: a holed plate's hole, else the
/// lowest cone's bottom.
fn outlet(s: &Scenario) -> Option<Outlet> {
    let walls = final_walls(s);
    let plate = walls.iter().find_map(|w| match w {
        WallGeometry::HoledPlate { hole, .. } => Some(Outlet::Plate {
            hydraulic_m: match *hole {
                Hole::Circle { radius_m } => 2.0 * radius_m,
                Hole::Rectangle { half_x_m, half_y_m } => {
                    4.0 * (4.0 * half_x_m * half_y_m) / (4.0 * (half_x_m + half_y_m))
                }
            },
        }),
        _ => None,
    });
    plate.or_else(|| {
        walls
            .iter()
            .filter_map(|w| match w {
                WallGeometry::Revolution(r) if r.radius_bottom_m < r.radius_top_m => Some(*r),
                _ => None,
            })
            .min_by(|a, b| a.z_bottom_m.total_cmp(&b.z_bottom_m))
            .map(|r| Outlet::Cone {
                diameter_m: 2.0 * r.radius_bottom_m,
                half_angle_rad: ((r.radius_top_m - r.radius_bottom_m) / (r.z_top_m - r.z_bottom_m))
                    .atan(),
            })
    })
}

/// Rose & Tanaka's hopper factor (Nedderman 1992, eq. 10.26): F = (tan θ
/// tan φ_d)^−0.35 for a half-angle θ below 90° − φ_d, else 1 (a flat
/// bottom); φ_d, the angle of the stagnant zone's boundary to the
/// horizontal, is taken as 45°.
fn rose_tanaka(half_angle_rad: f64) -> f64 {
    let phi_d = 45f64.to_radians();
    if half_angle_rad < std::f64::consts::FRAC_PI_2 - phi_d {
        (half_angle_rad.tan() * phi_d.tan()).powf(-0.35)
    } else {
        1.0
    }
}

pub(super) fn trend_plots(
    dir: &Path,
    summary: &Summary,
    history: &History,
) -> Result<Vec<(String, String)>> {
    let mut images = Vec::new();
    for r in &summary.results {
        let column = format!("{}/{}", r.case, r.metric);
        let values = history.series(&column);
        // Against the run's date, in days since the history's first run
        // (its row number where a date does not parse); one run is given a
        // day either side.
        let days: Vec<Option<f64>> = history
            .rows
            .iter()
            .map(|(fixed, _)| {
                humantime::parse_rfc3339_weak(&fixed[0])
                    .ok()
                    .and_then(|t| t.duration_since(std::time::UNIX_EPOCH).ok())
                    .map(|d| d.as_secs_f64() / 86400.0)
            })
            .collect();
        let dated = days.iter().all(Option::is_some);
        let start = days.iter().flatten().copied().fold(f64::INFINITY, f64::min);
        let points: Vec<(f64, f64)> = values
            .iter()
            .enumerate()
            .filter_map(|(k, v)| {
                let x = if dated {
                    days[k]? - start
                } else {
                    k as f64 + 1.0
                };
                v.map(|v| (x, v))
            })
            .collect();
        let first_date = history.rows.first().map_or("", |(f, _)| f[0].as_str());
        let x_label = if dated {
            format!("days since the first run ({first_date})")
        } else {
            "run".to_string()
        };
        if points.is_empty() {
            continue;
        }
        // The pass region against today's references: within the tolerance
        // of both.
        let band = match (r.yade, r.liggghts, r.tolerance) {
            (Some(y), Some(l), Some(tol)) => Some((y.max(l) - tol, y.min(l) + tol)),
            _ => None,
        };
        let file = format!("trend_{}_{}.svg", r.case, r.metric);
        plots::line_plot(
            &dir.join(&file),
            &LinePlot {
                title: &column,
                x_label: &x_label,
                y_label: &format!("{} ({})", r.metric, r.unit),
                log_y: false,
                curves: vec![Curve::line(summary.engine.clone(), points)],
                band,
                markers: true,
            },
        )?;
        images.push((
            file,
            format!("{column} over the history, with the pass band of the current references"),
        ));
    }
    Ok(images)
}

//! The report's curves of an ensemble case: for each engine, the mean over
//! its realizations with a band of one standard deviation either side, so
//! that a plot shows the spread a verdict is judged against, not one
//! realization that may sit at its edge.

use std::path::Path;

use crate::error::{Error, InputError, Result};
use crate::metrics::bed::{self, SamplingBox};
use crate::metrics::contacts::Contacts;
use crate::record::RunRecord;
use crate::scenario::Scenario;
use crate::validate::case_metrics::final_walls;

/// Which curve a band belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CurveKind {
    /// Kinetic energy (J) against time (s); averaged in ln (it spans
    /// decades), so the band is the geometric mean ×/÷ e^σ.
    KineticEnergy,
    /// Packing fraction against slab centre z (m) in the sampling box.
    PhiProfile,
    /// Discharged mass (kg) against time (s).
    DischargedMass,
}

impl CurveKind {
    pub const ALL: [CurveKind; 3] = [
        CurveKind::KineticEnergy,
        CurveKind::PhiProfile,
        CurveKind::DischargedMass,
    ];

    pub fn name(self) -> &'static str {
        match self {
            CurveKind::KineticEnergy => "kinetic_energy",
            CurveKind::PhiProfile => "phi_profile",
            CurveKind::DischargedMass => "discharged_mass",
        }
    }

    fn log(self) -> bool {
        self == CurveKind::KineticEnergy
    }

    /// One realization's curve.
    fn of(
        self,
        scenario: &Scenario,
        record: &RunRecord,
        box_slab: Option<(SamplingBox, f64)>,
    ) -> Vec<(f64, f64)> {
        match self {
            CurveKind::KineticEnergy => record
                .samples
                .iter()
                .map(|s| (s.t_s, s.kinetic_energy_j()))
                .collect(),
            CurveKind::DischargedMass => match scenario.discharge {
                Some(_) => record
                    .samples
                    .iter()
                    .map(|s| (s.t_s, s.discharged_kg))
                    .collect(),
                None => Vec::new(),
            },
            CurveKind::PhiProfile => match box_slab {
                Some((sampling, slab_m)) => {
                    let spheres: Vec<_> =
                        record.final_state.spheres.iter().map(|(_, s)| *s).collect();
                    let contacts = Contacts::find(&spheres, &final_walls(scenario));
                    bed::bed_statistics(&spheres, &contacts, &sampling, slab_m).profile
                }
                None => Vec::new(),
            },
        }
    }
}

/// A point of an ensemble curve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BandPoint {
    pub x: f64,
    pub mean: f64,
    pub lo: f64,
    pub hi: f64,
}

/// One engine's ensemble curve of one kind.
#[derive(Debug, Clone, PartialEq)]
pub struct Band {
    pub engine: String,
    pub kind: CurveKind,
    pub realizations: usize,
    pub points: Vec<BandPoint>,
}

/// The bands of every curve kind the case has, for each engine with at
/// least two realizations: `records` are (engine, its realizations), and
/// `scenario` is realization 0 (walls and events are the same in all).
pub fn bands(
    scenario: &Scenario,
    records: &[(String, Vec<&RunRecord>)],
    box_slab: Option<(SamplingBox, f64)>,
) -> Vec<Band> {
    let mut out = Vec::new();
    for kind in CurveKind::ALL {
        for (engine, runs) in records {
            if runs.len() < 2 {
                continue;
            }
            let curves: Vec<Vec<(f64, f64)>> = runs
                .iter()
                .map(|r| kind.of(scenario, r, box_slab))
                .collect();
            let points = band_of(&curves, kind.log());
            if !points.is_empty() {
                out.push(Band {
                    engine: engine.clone(),
                    kind,
                    realizations: runs.len(),
                    points,
                });
            }
        }
    }
    out
}

/// Mean and mean ± σ at the x of the longest curve; each curve is
/// interpolated linearly there and left out beyond its own x range (a
/// realization whose bed ends lower adds nothing above its top). With
/// `log`, the statistics are of ln y over the positive values.
pub fn band_of(curves: &[Vec<(f64, f64)>], log: bool) -> Vec<BandPoint> {
    let Some(grid) = curves.iter().max_by_key(|c| c.len()) else {
        return Vec::new();
    };
    let forward = |y: f64| if log { y.ln() } else { y };
    let back = |y: f64| if log { y.exp() } else { y };
    grid.iter()
        .filter_map(|&(x, _)| {
            let values: Vec<f64> = curves
                .iter()
                .filter_map(|c| interpolate(c, x))
                .filter(|y| y.is_finite() && (!log || *y > 0.0))
                .map(forward)
                .collect();
            if values.len() < 2 {
                return None;
            }
            let n = values.len() as f64;
            let mean = values.iter().sum::<f64>() / n;
            let sd = (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
            Some(BandPoint {
                x,
                mean: back(mean),
                lo: back(mean - sd),
                hi: back(mean + sd),
            })
        })
        .collect()
}

/// y at x on a curve sorted by x, None outside its range.
fn interpolate(curve: &[(f64, f64)], x: f64) -> Option<f64> {
    let i = curve.partition_point(|p| p.0 < x);
    let &(x1, y1) = curve.get(i)?;
    if x1 == x {
        return Some(y1);
    }
    let &(x0, y0) = curve.get(i.checked_sub(1)?)?;
    Some(y0 + (y1 - y0) * (x - x0) / (x1 - x0))
}

const HEADER: [&str; 7] = ["engine", "curve", "realizations", "x", "mean", "lo", "hi"];

/// Writes the bands as CSV (for `talus report DIR` to draw them again).
pub fn write(path: &Path, bands: &[Band]) -> Result<()> {
    crate::io::write_atomically(path, |w| {
        let mut csv = csv::Writer::from_writer(w);
        csv.write_record(HEADER).map_err(std::io::Error::other)?;
        for b in bands {
            for p in &b.points {
                csv.write_record([
                    b.engine.clone(),
                    b.kind.name().to_string(),
                    b.realizations.to_string(),
                    format!("{:e}", p.x),
                    format!("{:e}", p.mean),
                    format!("{:e}", p.lo),
                    format!("{:e}", p.hi),
                ])
                .map_err(std::io::Error::other)?;
            }
        }
        csv.flush()
    })
}

/// Reads a file written by `write`.
pub fn read(path: &Path) -> Result<Vec<Band>> {
    let bad = |line: u64, what: String| {
        Error::Input(InputError::line(
            path,
            line,
            what,
            "run `talus validate --report` again to rewrite the report's data",
        ))
    };
    let mut reader = csv::Reader::from_path(path).map_err(|e| bad(1, e.to_string()))?;
    let header = reader.headers().map_err(|e| bad(1, e.to_string()))?.clone();
    if header.iter().ne(HEADER) {
        return Err(bad(1, format!("header must be `{}`", HEADER.join(","))));
    }
    let mut bands: Vec<Band> = Vec::new();
    for (i, row) in reader.records().enumerate() {
        let line = i as u64 + 2;
        let row = row.map_err(|e| bad(line, e.to_string()))?;
        let kind = CurveKind::ALL
            .into_iter()
            .find(|k| k.name() == &row[1])
            .ok_or_else(|| bad(line, format!("unknown curve `{}`", &row[1])))?;
        let number = |c: usize| -> Result<f64> {
            row[c].parse::<f64>().map_err(|_| {
                bad(
                    line,
                    format!("`{}` in column {} is not a number", &row[c], HEADER[c]),
                )
            })
        };
        let realizations = row[2].parse::<usize>().map_err(|_| {
            bad(
                line,
                format!("`{}` is not a count of realizations", &row[2]),
            )
        })?;
        let point = BandPoint {
            x: number(3)?,
            mean: number(4)?,
            lo: number(5)?,
            hi: number(6)?,
        };
        match bands.last_mut() {
            Some(b) if b.engine == row[0] && b.kind == kind => b.points.push(point),
            _ => bands.push(Band {
                engine: row[0].to_string(),
                kind,
                realizations,
                points: vec![point],
            }),
        }
    }
    Ok(bands)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_band_is_the_mean_and_one_standard_deviation_of_the_realizations() {
        // Two lines y = x and y = x + 2 on the same grid: mean x + 1,
        // sample σ √2.
        let a: Vec<(f64, f64)> = (0..5).map(|i| (i as f64, i as f64)).collect();
        let b: Vec<(f64, f64)> = (0..5).map(|i| (i as f64, i as f64 + 2.0)).collect();
        let band = band_of(&[a, b], false);
        assert_eq!(band.len(), 5);
        for p in &band {
            assert!((p.mean - (p.x + 1.0)).abs() < 1e-12);
            assert!((p.hi - p.mean - 2f64.sqrt()).abs() < 1e-12);
            assert!((p.mean - p.lo - 2f64.sqrt()).abs() < 1e-12);
        }
    }

    #[test]
    fn a_shorter_realization_is_interpolated_and_left_out_beyond_its_end() {
        let long = vec![(0.0, 1.0), (1.0, 1.0), (2.0, 1.0), (3.0, 5.0)];
        let coarse = vec![(0.0, 3.0), (2.0, 5.0)];
        let third = vec![(0.0, 2.0), (3.0, 2.0)];
        let band = band_of(&[long, coarse, third], false);
        // x = 1: 1, 4 (interpolated), 2 → mean 7/3.
        assert!((band[1].mean - 7.0 / 3.0).abs() < 1e-12);
        // x = 3: the coarse curve ends at 2, so only 5 and 2 count.
        assert!((band[3].mean - 3.5).abs() < 1e-12);
    }

    #[test]
    fn a_log_band_is_the_geometric_mean_times_and_over_e_to_sigma() {
        let a = vec![(0.0, 1e-3)];
        let b = vec![(0.0, 1e-5)];
        let p = band_of(&[a, b], true)[0];
        assert!((p.mean / 1e-4 - 1.0).abs() < 1e-12);
        assert!((p.hi / p.mean - p.mean / p.lo).abs() < 1e-9);
        assert!(p.lo > 0.0);
    }

    #[test]
    fn bands_read_back_as_written() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("bands.csv");
        let bands = vec![
            Band {
                engine: "cpu".into(),
                kind: CurveKind::KineticEnergy,
                realizations: 4,
                points: vec![BandPoint {
                    x: 0.5,
                    mean: 1e-3,
                    lo: 5e-4,
                    hi: 2e-3,
                }],
            },
            Band {
                engine: "yade".into(),
                kind: CurveKind::PhiProfile,
                realizations: 16,
                points: vec![
                    BandPoint {
                        x: 0.01,
                        mean: 0.6,
                        lo: 0.59,
                        hi: 0.61,
                    },
                    BandPoint {
                        x: 0.014,
                        mean: 0.58,
                        lo: 0.57,
                        hi: 0.59,
                    },
                ],
            },
        ];
        write(&path, &bands).unwrap();
        assert_eq!(read(&path).unwrap(), bands);
        std::fs::write(&path, "engine,curve\ncpu,x\n").unwrap();
        let e = read(&path).unwrap_err().to_string();
        assert!(e.contains("bands.csv") && e.contains("header"), "{e}");
    }
}

//! The metrics a case can be judged by, computed from one engine's run
//! record (talus's own, or a stored reference read back), the same code for
//! every engine.

use crate::metrics::bed::{bed_statistics, BedStatistics, SamplingBox};
use crate::metrics::contacts::Contacts;
use crate::metrics::{discharge, energy, impact};
use crate::physics::sphere::Sphere;
use crate::physics::Vec3;
use crate::record::RunRecord;
use crate::scenario::Scenario;

macro_rules! metrics {
    ($($variant:ident => $name:literal, $unit:literal, $about:literal;)*) => {
        #[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
        pub enum Metric { $($variant),* }

        impl Metric {
            pub const ALL: &'static [Metric] = &[$(Metric::$variant),*];

            pub fn name(self) -> &'static str {
                match self { $(Metric::$variant => $name),* }
            }

            /// Unit for tables and axis labels ("1" for a ratio).
            pub fn unit(self) -> &'static str {
                match self { $(Metric::$variant => $unit),* }
            }

            pub fn about(self) -> &'static str {
                match self { $(Metric::$variant => $about),* }
            }
        }
    };
}

metrics! {
    RestitutionPair => "restitution_pair", "1", "separation / approach speed of spheres 0 and 1";
    RestitutionWall => "restitution_wall", "1", "rebound / impact speed of sphere 2 on the floor";
    ContactTimePair => "contact_time_pair_s", "s", "duration of the 0–1 contact";
    ContactTimeWall => "contact_time_wall_s", "s", "duration of sphere 2's floor contact";
    PeakOverlapPair => "peak_overlap_pair_m", "m", "largest 0–1 overlap";
    PeakOverlapWall => "peak_overlap_wall_m", "m", "largest overlap of sphere 2 with the floor";
    EnergyDrift => "energy_drift", "1", "max |E(t) − E(0)| / E(0)";
    PhiCentral => "phi_central", "1", "packing fraction in the sampling box (exact volumes)";
    CoordinationCentral => "coordination_central", "1", "mean contacts of spheres in the sampling box";
    CoordinationNoRattlers => "coordination_central_no_rattlers", "1", "the same without spheres of < 2 contacts";
    CoordinationAll => "coordination_all", "1", "mean contacts of all spheres";
    OverlapMeanRel => "overlap_mean_rel", "1", "mean δ/R* of sphere–sphere contacts";
    OverlapMedianRel => "overlap_median_rel", "1", "median δ/R*";
    OverlapP95Rel => "overlap_p95_rel", "1", "95th percentile of δ/R*";
    OverlapMaxRel => "overlap_max_rel", "1", "largest δ/R*";
    OverlapMeanOverMeanRadius => "overlap_mean_over_mean_radius", "1", "mean δ/⟨r⟩ of sphere–sphere contacts";
    OverlapMaxOverMeanRadius => "overlap_max_over_mean_radius", "1", "largest δ/⟨r⟩";
    WallOverlapMeanRel => "wall_overlap_mean_rel", "1", "mean δ/r of sphere–wall contacts";
    WallOverlapP95Rel => "wall_overlap_p95_rel", "1", "95th percentile of δ/r of sphere–wall contacts";
    WallOverlapMaxRel => "wall_overlap_max_rel", "1", "largest δ/r of sphere–wall contacts";
    BedHeight => "bed_height_m", "m", "the free surface: mean top (z + r) of the 5 % highest spheres";
    FinalKineticEnergy => "ke_final_J", "J", "kinetic energy at the end";
    KineticEnergyHalfTime => "ke_half_time_s", "s", "time from the peak kinetic energy to its fall below half of it";
    DischargeRate => "discharge_rate_kg_s", "kg/s", "least-squares slope of discharged mass in the steady window";
    DischargedMass => "discharged_kg", "kg", "mass discharged by the end";
}

impl Metric {
    pub fn from_name(name: &str) -> Option<Metric> {
        Metric::ALL.iter().copied().find(|m| m.name() == name)
    }

    pub fn names() -> Vec<&'static str> {
        Metric::ALL.iter().map(|m| m.name()).collect()
    }

    /// The bed metrics: computed from the final snapshot with the case's
    /// sampling box.
    pub fn needs_sampling_box(self) -> bool {
        matches!(
            self,
            Metric::PhiCentral
                | Metric::CoordinationCentral
                | Metric::CoordinationNoRattlers
                | Metric::CoordinationAll
                | Metric::OverlapMeanRel
                | Metric::OverlapMedianRel
                | Metric::OverlapP95Rel
                | Metric::OverlapMaxRel
                | Metric::OverlapMeanOverMeanRadius
                | Metric::OverlapMaxOverMeanRadius
                | Metric::WallOverlapMeanRel
                | Metric::WallOverlapP95Rel
                | Metric::WallOverlapMaxRel
        )
    }
}

/// One engine's run of a case, with what its metrics are computed from.
pub struct Evaluated<'a> {
    pub scenario: &'a Scenario,
    pub record: &'a RunRecord,
    pub bed: Option<BedStatistics>,
}

impl<'a> Evaluated<'a> {
    pub fn new(
        scenario: &'a Scenario,
        record: &'a RunRecord,
        sampling: Option<SamplingBox>,
        slab_m: f64,
    ) -> Self {
        let spheres: Vec<Sphere> = record.final_state.spheres.iter().map(|(_, s)| *s).collect();
        let bed = sampling.map(|b| {
            let contacts = Contacts::find(&spheres, &final_walls(scenario));
            bed_statistics(&spheres, &contacts, &b, slab_m)
        });
        Evaluated {
            scenario,
            record,
            bed,
        }
    }

    /// The metric's value, or why it cannot be computed for this run.
    pub fn value(&self, metric: Metric) -> Result<f64, String> {
        let last = self.record.samples.last().ok_or("the run has no samples")?;
        // A statistic of an empty sample is no measurement: an error, never
        // a zero that matches another engine's zero.
        let bed = || match self.bed.as_ref() {
            None => Err("no sampling box".to_string()),
            Some(b) if b.central_count == 0 => {
                Err("the sampling box holds no sphere centre of the final state".to_string())
            }
            Some(b) => Ok(b),
        };
        let pairs = || match bed()? {
            b if b.overlap_rel.count == 0 => {
                Err("no sphere–sphere contact in the final state".to_string())
            }
            b => Ok(b),
        };
        let wall_contacts = || match bed()? {
            b if b.wall_overlap_rel.count == 0 => {
                Err("no sphere–wall contact in the final state".to_string())
            }
            b => Ok(b),
        };
        let velocity = |id: usize| -> Result<Vec3, String> {
            self.record
                .final_state
                .spheres
                .iter()
                .find(|(i, _)| *i == id)
                .map(|(_, s)| s.velocity_m_s)
                .ok_or(format!("sphere {id} is not in the final state"))
        };
        let initial_velocity = |id: usize| -> Result<Vec3, String> {
            self.scenario
                .spheres
                .get(id)
                .map(|s| s.velocity_m_s)
                .ok_or(format!("the scenario has no sphere {id}"))
        };
        let impact_of = |ids: &[usize], wall: bool| -> Result<impact::Impact, String> {
            let history = if wall {
                impact::overlap_history(&self.record.trajectories, ids, impact::floor_overlap)
            } else {
                impact::overlap_history(&self.record.trajectories, ids, impact::pair_overlap)
            };
            impact::first_impact(&history).ok_or(format!(
                "no complete contact of spheres {ids:?} in the trajectories"
            ))
        };
        Ok(match metric {
            Metric::RestitutionPair => {
                let approach = (initial_velocity(1)? - initial_velocity(0)?).x;
                (velocity(1)? - velocity(0)?).x / -approach
            }
            Metric::RestitutionWall => velocity(2)?.z / -initial_velocity(2)?.z,
            Metric::ContactTimePair => impact_of(&[0, 1], false)?.contact_time_s,
            Metric::ContactTimeWall => impact_of(&[2], true)?.contact_time_s,
            Metric::PeakOverlapPair => impact_of(&[0, 1], false)?.peak_overlap_m,
            Metric::PeakOverlapWall => impact_of(&[2], true)?.peak_overlap_m,
            Metric::EnergyDrift => energy::max_relative_drift(&self.record.samples),
            Metric::PhiCentral => bed()?.packing_fraction,
            Metric::CoordinationCentral => bed()?.coordination_central,
            Metric::CoordinationNoRattlers => bed()?.coordination_central_no_rattlers,
            Metric::CoordinationAll => bed()?.coordination_all,
            Metric::OverlapMeanRel => pairs()?.overlap_rel.mean,
            Metric::OverlapMedianRel => pairs()?.overlap_rel.median,
            Metric::OverlapMeanOverMeanRadius => pairs()?.overlap_mean_radius_rel.mean,
            Metric::OverlapMaxOverMeanRadius => pairs()?.overlap_mean_radius_rel.max,
            Metric::WallOverlapMeanRel => wall_contacts()?.wall_overlap_rel.mean,
            Metric::OverlapP95Rel => pairs()?.overlap_rel.p95,
            Metric::OverlapMaxRel => pairs()?.overlap_rel.max,
            Metric::WallOverlapMaxRel => wall_contacts()?.wall_overlap_rel.max,
            Metric::WallOverlapP95Rel => wall_contacts()?.wall_overlap_rel.p95,
            Metric::BedHeight => crate::metrics::bed::free_surface_m(
                &self
                    .record
                    .final_state
                    .spheres
                    .iter()
                    .map(|(_, s)| *s)
                    .collect::<Vec<_>>(),
            )
            .ok_or("the final state holds no sphere")?,
            Metric::FinalKineticEnergy => last.kinetic_energy_j(),
            Metric::KineticEnergyHalfTime => energy::decay_time_s(&self.record.samples, 0.5)
                .ok_or("the kinetic energy never falls below half of its peak")?,
            Metric::DischargeRate => {
                discharge::flow_rate(&self.record.samples)
                    .ok_or("too few samples in the steady discharge window")?
                    .rate_kg_s
            }
            Metric::DischargedMass => last.discharged_kg,
        })
    }
}

impl Metric {
    /// Why `scenario` (with the case's sampling box) cannot produce this
    /// metric in any engine, or `None` if it can: a threshold for such a
    /// metric is a configuration error, not a regression.
    pub fn unavailable(
        self,
        scenario: &Scenario,
        sampling_box: Option<(Vec3, Vec3)>,
    ) -> Option<String> {
        let tracked = |ids: &[usize]| {
            ids.iter()
                .all(|id| scenario.output.trajectory_ids.contains(id))
        };
        let spheres = scenario.spheres.len();
        let floor = scenario
            .walls
            .iter()
            .any(|w| matches!(w.geometry, crate::physics::walls::WallGeometry::HalfSpace { normal, .. } if normal.z > 0.5));
        match self {
            Metric::RestitutionPair if spheres < 2 => {
                Some("the case has fewer than 2 spheres".into())
            }
            Metric::RestitutionPair
                if (scenario.spheres[1].velocity_m_s - scenario.spheres[0].velocity_m_s).x
                    == 0.0 =>
            {
                Some("spheres 0 and 1 do not approach along x at the start".into())
            }
            Metric::RestitutionWall if spheres < 3 || !floor => {
                Some("the case has no sphere 2 and floor".into())
            }
            Metric::RestitutionWall if scenario.spheres[2].velocity_m_s.z == 0.0 => {
                Some("sphere 2 does not move towards the floor at the start".into())
            }
            Metric::ContactTimePair | Metric::PeakOverlapPair if !tracked(&[0, 1]) => {
                Some("spheres 0 and 1 are not in output.trajectory_ids".into())
            }
            Metric::ContactTimeWall | Metric::PeakOverlapWall if !tracked(&[2]) || !floor => {
                Some("sphere 2 is not in output.trajectory_ids, or there is no floor".into())
            }
            Metric::DischargeRate | Metric::DischargedMass if scenario.discharge.is_none() => {
                Some("the scenario has no [discharge] section".into())
            }
            m if m.needs_sampling_box() => {
                let (lo, hi) = sampling_box?;
                let d = &scenario.domain;
                let inside = (0..3).all(|a| lo[a] >= d.min_m[a] && hi[a] <= d.max_m[a]);
                (!inside).then(|| {
                    format!(
                        "the sampling box {:?} .. {:?} m is not inside the domain {:?} .. {:?} m",
                        lo.as_slice(),
                        hi.as_slice(),
                        d.min_m.as_slice(),
                        d.max_m.as_slice()
                    )
                })
            }
            _ => None,
        }
    }
}

/// The wall geometries switched on at the end of the run.
pub fn final_walls(scenario: &Scenario) -> Vec<crate::physics::walls::WallGeometry> {
    let mut enabled: Vec<bool> = scenario.walls.iter().map(|w| w.enabled).collect();
    for e in &scenario.events {
        for &w in &e.wall_indices {
            enabled[w] = e.enabled;
        }
    }
    scenario
        .walls
        .iter()
        .zip(enabled)
        .filter(|(_, on)| *on)
        .map(|(w, _)| w.geometry)
        .collect()
}

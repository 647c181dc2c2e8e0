//! The DEM step's motion: the half kicks and drift of velocity Verlet, the
//! removal of escaped spheres, and the list rebuilds and re-sorts between them.

use rayon::prelude::*;

use super::{CpuEngine, Load, BLOCK};
use crate::error::Result;
use crate::physics::integrator::{drift, half_kick, half_kick_increments};
use crate::physics::law::ContactLaw;
use crate::physics::Vec3;
use crate::scenario::{escape, staying_box, stays, Escape};

impl CpuEngine {
    /// Removes spheres below the removal plane (discharged) or outside the
    /// domain (lost).
    pub(super) fn remove_escaped(&mut self) {
        let s = &mut self.spheres;
        for i in 0..s.active.len() {
            if !s.active[i] {
                continue;
            }
            if let Some(how) = escape(&self.domain, self.discharge, &s.position_m[i]) {
                s.active[i] = false;
                s.velocity_m_s[i] = Vec3::zeros();
                s.angular_velocity_rad_s[i] = Vec3::zeros();
                self.loads[i] = Load::default();
                match how {
                    Escape::Discharged => self.removed_discharged_kg += s.mass_kg[i],
                    Escape::Lost => self.n_lost += 1,
                }
            }
        }
    }

    /// The last step's second half kick (when pending), this step's first
    /// half kick, and the drift of every sphere in one pass (each sphere
    /// reads and writes only its own state: one sweep over memory instead of
    /// five). Both half kicks use the same forces, the last step's: their
    /// increment is computed once and added twice, one kick after the
    /// other, so the arithmetic is that of a separate kick pass. Returns
    /// whether some active sphere left the domain or passed the removal
    /// plane, and whether some other moved past the neighbour list's half
    /// skin.
    fn kick_and_drift(&mut self) -> (bool, bool) {
        let dt = self.dt_s;
        let second_half = std::mem::take(&mut self.half_kick_pending);
        let (domain, discharge) = (&self.domain, self.discharge);
        let stay = staying_box(domain, discharge);
        let (built_at, half_skin_sq, unbuilt) = self.neighbours.half_skin_test();
        let s = &mut self.spheres;
        let b = BLOCK;
        let motion = (
            s.position_m.par_chunks_mut(b),
            s.velocity_m_s.par_chunks_mut(b),
            s.angular_velocity_rad_s.par_chunks_mut(b),
        );
        // Zipped slices, not indices (no bounds checks), and the escape test
        // only for spheres outside the staying box: 190 instructions a
        // sphere before, most of them those (callgrind, the pour at 8000).
        (motion.into_par_iter(), self.loads.par_chunks(b))
            .into_par_iter()
            .enumerate()
            .map(|(block, ((xs, vs, ws), loads))| {
                let slots = block * b..block * b + loads.len();
                let own = s.inv_mass[slots.clone()]
                    .iter()
                    .zip(&s.inv_inertia[slots.clone()])
                    .zip(&s.active[slots.clone()])
                    .zip(&built_at[slots]);
                let (mut escaped, mut outgrown) = (false, false);
                let motion = xs.iter_mut().zip(vs.iter_mut()).zip(ws.iter_mut());
                for (((x, v), w), (load, (((&inv_m, &inv_i), &active), x0))) in
                    motion.zip(loads.iter().zip(own))
                {
                    let (f, t) = (&load.force_n, &load.torque_n_m);
                    let (dv, dw) = half_kick_increments(f, t, inv_m, inv_i, dt);
                    if second_half {
                        (*v, *w) = (*v + dv, *w + dw);
                    }
                    (*v, *w) = (*v + dv, *w + dw);
                    drift(x, v, dt);
                    if !active {
                        continue;
                    }
                    let far = unbuilt | ((*x - x0).norm_squared() > half_skin_sq);
                    if stays(x, &stay) {
                        outgrown |= far;
                    } else if escape(domain, discharge, x).is_some() {
                        escaped = true;
                    } else {
                        outgrown |= far;
                    }
                }
                (escaped, outgrown)
            })
            .reduce(|| (false, false), |a, b| (a.0 || b.0, a.1 || b.1))
    }

    /// Applies the pending second half kick: the velocities are then those
    /// of the step's end. Everything that reads them calls this first; the
    /// next step would apply it in its own first pass (a separate kick pass
    /// over every sphere cost the pour at N = 64000 an eighth of a step).
    pub(super) fn settle(&mut self) {
        if std::mem::take(&mut self.half_kick_pending) {
            self.kick();
        }
    }

    /// Second half kick with the new forces.
    fn kick(&mut self) {
        let dt = self.dt_s;
        let s = &mut self.spheres;
        let b = BLOCK;
        let motion = (
            s.velocity_m_s.par_chunks_mut(b),
            s.angular_velocity_rad_s.par_chunks_mut(b),
        );
        (motion.into_par_iter(), self.loads.par_chunks(b))
            .into_par_iter()
            .enumerate()
            .for_each(|(block, ((vs, ws), loads))| {
                for (k, load) in loads.iter().enumerate() {
                    let i = block * b + k;
                    let (inv_m, inv_i) = (s.inv_mass[i], s.inv_inertia[i]);
                    half_kick(
                        &mut vs[k],
                        &mut ws[k],
                        &load.force_n,
                        &load.torque_n_m,
                        inv_m,
                        inv_i,
                        dt,
                    );
                }
            });
    }

    pub(super) fn dem_step(&mut self, law: ContactLaw) -> Result<()> {
        let (escaped, outgrown) = self.kick_and_drift();
        if escaped {
            self.remove_escaped();
        }
        if outgrown {
            // Between two sorts a sphere moves at most two skins (half of
            // one per build), with the default skin under a quarter of a
            // cell, so the cell order barely decays (LAMMPS, and LIGGGHTS
            // after it, sorts every 1000 steps by default: `atom_modify
            // sort`); sorting more often costs more than it saves
            // (docs/cost-model.md, "Measurements behind code choices").
            // The build count is in a checkpoint, so a resumed run sorts
            // where it would have.
            if self.neighbours.builds().is_multiple_of(SORT_EVERY_BUILDS) {
                self.sort_by_cell();
            }
            self.rebuild_neighbours();
        }
        self.compute_loads(law, true)?;
        self.half_kick_pending = true;
        Ok(())
    }
}

/// List builds per re-sort of the spheres into cell order (see `dem_step`).
const SORT_EVERY_BUILDS: u64 = 4;

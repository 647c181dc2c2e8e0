//! The CPU engine's complete state as checkpoint blobs (exact bits), and
//! back: a restored engine steps on exactly as the saved one would have.
//! Scratch (the grid) is not saved; it is rebuilt.

use serde_json::json;

use super::history::KeptContacts;
use super::{CpuEngine, Load, Tally};
use crate::engine::checkpoint::EngineState;
use crate::error::{Error, Result};
use crate::physics::Vec3;

impl CpuEngine {
    pub(super) fn save(&self) -> EngineState {
        let s = &self.spheres;
        let mut state = EngineState {
            meta: json!({
                "step_index": self.step_index,
                "removed_discharged_kg": self.removed_discharged_kg,
                "n_lost": self.n_lost,
                "wall_enabled": self.wall_enabled,
            }),
            blobs: Vec::new(),
        };
        state.put_vec3s("position_m", &s.position_m);
        state.put_vec3s("velocity_m_s", &s.velocity_m_s);
        state.put_vec3s("angular_velocity_rad_s", &s.angular_velocity_rad_s);
        state.put_vec3s("previous_position_m", &s.previous_position_m);
        state.put("active", s.active.iter().map(|&a| a as u8).collect());
        // Every table is saved in slot order, with the id of each slot.
        state.put_u32s("sphere_id_of_slot", &s.id);
        let loads = &self.loads;
        // One blob per field of the loads (what the next half kick reads).
        let vec3s = |f: fn(&Load) -> Vec3| loads.iter().map(f).collect::<Vec<_>>();
        let f64s = |f: fn(&Load) -> f64| loads.iter().map(f).collect::<Vec<_>>();
        let u32s = |f: fn(&Load) -> u32| loads.iter().map(f).collect::<Vec<_>>();
        state.put_vec3s("force_n", &vec3s(|l| l.force_n));
        state.put_vec3s("torque_n_m", &vec3s(|l| l.torque_n_m));
        state.put_f64s(
            "tally_elastic_energy_j",
            &f64s(|l| l.tally.elastic_energy_j),
        );
        state.put_f64s("tally_overlap_max_rel", &f64s(|l| l.tally.overlap_max_rel));
        state.put_u32s("tally_n_contacts", &u32s(|l| l.tally.n_contacts));
        state.put_u32s("tally_n_wall_contacts", &u32s(|l| l.tally.n_wall_contacts));
        // The springs per sphere (`history`), whatever slots their
        // spheres are in.
        let kept = self
            .kept
            .clone()
            .unwrap_or_else(|| KeptContacts::of_pairs(&self.neighbours, &self.pair_shear_m));
        state.put_u32s("history_start", &kept.start);
        state.put_u32s("history_partners", &kept.partners);
        state.put_vec3s("history_shear_m", &kept.shear_m);
        let touching = |row: usize, w: usize| self.wall_touching[row] & (1 << w) != 0;
        state.put_vec3s(
            "wall_shear_m",
            &live_only(
                &self.wall_shear_m,
                self.walls.len().max(1),
                Vec3::zeros(),
                touching,
            ),
        );
        self.neighbours.save(&mut state);
        state
    }

    pub(super) fn restore(&mut self, state: &EngineState) -> Result<()> {
        let n = self.spheres.active.len();
        let meta = &state.meta;
        let bad = |key: &str| Error::Simulation {
            time_s: 0.0,
            message: format!("the checkpoint's engine state has no valid `{key}`"),
            fix: "start the run again".into(),
        };
        let step_index = meta["step_index"]
            .as_u64()
            .ok_or_else(|| bad("step_index"))?;
        let removed = meta["removed_discharged_kg"]
            .as_f64()
            .ok_or_else(|| bad("removed_discharged_kg"))?;
        let n_lost = meta["n_lost"].as_u64().ok_or_else(|| bad("n_lost"))?;
        let wall_enabled: Vec<bool> = serde_json::from_value(meta["wall_enabled"].clone())
            .map_err(|_| bad("wall_enabled"))?;
        if wall_enabled.len() != self.wall_enabled.len() {
            return Err(bad("wall_enabled"));
        }
        let wall_slots_total = self.wall_shear_m.len();
        let force = state.vec3s("force_n", n)?;
        let torque = state.vec3s("torque_n_m", n)?;
        let elastic = state.f64s("tally_elastic_energy_j", n)?;
        let overlap = state.f64s("tally_overlap_max_rel", n)?;
        let contacts = state.u32s("tally_n_contacts", Some(n))?;
        let wall_contacts = state.u32s("tally_n_wall_contacts", Some(n))?;
        let active = state.blob("active")?;
        if active.len() != n {
            return Err(bad("active"));
        }
        let kept_start = state.u32s("history_start", Some(n + 1))?;
        let kept_partners = state.u32s("history_partners", None)?;
        let kept_shear = state.vec3s("history_shear_m", kept_partners.len())?;
        let rows_consistent = kept_start[0] == 0
            && kept_start.windows(2).all(|w| w[0] <= w[1])
            && kept_start[n] as usize == kept_partners.len()
            && kept_partners.iter().all(|&p| (p as usize) < n);
        if !rows_consistent {
            return Err(bad("history_partners"));
        }
        let kept = KeptContacts {
            start: kept_start,
            partners: kept_partners,
            shear_m: kept_shear,
        };
        let id = state.u32s("sphere_id_of_slot", Some(n))?;
        let mut slot_of_id = vec![u32::MAX; n];
        for (slot, &i) in id.iter().enumerate() {
            match slot_of_id.get_mut(i as usize) {
                Some(entry) if *entry == u32::MAX => *entry = slot as u32,
                _ => return Err(bad("sphere_id_of_slot")),
            }
        }
        // Radius, mass, inertia and material are the scenario's (not saved): moved
        // from this engine's slots to the saved ones.
        let order: Vec<u32> = id.iter().map(|&i| self.slot_of_id[i as usize]).collect();
        let s = &mut self.spheres;
        super::order::gather(&mut s.radius_m, &order);
        super::order::gather(&mut s.mass_kg, &order);
        super::order::gather(&mut s.inv_mass, &order);
        super::order::gather(&mut s.inv_inertia, &order);
        super::order::gather(&mut s.material, &order);
        s.id = id;
        self.slot_of_id = slot_of_id;
        s.position_m = state.vec3s("position_m", n)?;
        s.velocity_m_s = state.vec3s("velocity_m_s", n)?;
        s.angular_velocity_rad_s = state.vec3s("angular_velocity_rad_s", n)?;
        s.previous_position_m = state.vec3s("previous_position_m", n)?;
        s.active = active.iter().map(|&a| a != 0).collect();
        self.loads = (0..n)
            .map(|i| Load {
                force_n: force[i],
                torque_n_m: torque[i],
                tally: Tally {
                    elastic_energy_j: elastic[i],
                    n_contacts: contacts[i],
                    n_wall_contacts: wall_contacts[i],
                    overlap_max_rel: overlap[i],
                },
            })
            .collect();
        self.wall_shear_m = state.vec3s("wall_shear_m", wall_slots_total)?;
        // A spring of exactly zero and no spring act the same (a new contact
        // starts from zero), so the bits can be read back off the values.
        let walls = self.walls.len().max(1);
        self.wall_touching = self
            .wall_shear_m
            .chunks(walls)
            .map(|row| {
                row.iter()
                    .enumerate()
                    .filter(|(_, s)| **s != Vec3::zeros())
                    .fold(0u64, |bits, (w, _)| bits | 1 << w)
            })
            .collect();
        self.neighbours.restore(state, n, &self.spheres.radius_m)?;
        // Each pair's spring from what its first sphere kept; the pairs'
        // loads are the next force pass's.
        kept.pair_springs(&self.neighbours, &mut self.pair_shear_m);
        self.pair_loads.renew(&self.pair_shear_m, n);
        self.kept = None;
        self.step_index = step_index;
        self.removed_discharged_kg = removed;
        self.n_lost = n_lost;
        self.wall_enabled = wall_enabled;
        Ok(())
    }
}

/// `values` in rows of `width`, with each slot that `live(row, slot)` rejects
/// replaced by `empty`.
fn live_only<T: Copy>(
    values: &[T],
    width: usize,
    empty: T,
    live: impl Fn(usize, usize) -> bool,
) -> Vec<T> {
    values
        .chunks(width)
        .enumerate()
        .flat_map(|(row, slots)| {
            let live = &live;
            slots
                .iter()
                .enumerate()
                .map(move |(k, &v)| if live(row, k) { v } else { empty })
        })
        .collect()
}

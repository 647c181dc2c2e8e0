//! What the host reads back from the GPU engine: the sampled reduction,
//! the spheres, and for tests the forces, contacts, history, grid cells and
//! state texels, all put in scenario id order.

use bytemuck::Pod;

use super::params::CellFrame;
use super::{buffers, cast, reduce, spring_of, GpuEngine};
use crate::error::{Error, Result};
use crate::physics::sphere::Sphere;
use crate::physics::Vec3;
use crate::record::Sample;
use crate::scenario::GridKind;

impl GpuEngine {
    /// Buffers each per-sphere row table is split into (buffers.rs
    /// `RowChunk`; 1 unless the device's binding limit is smaller than a
    /// table).
    pub fn row_chunks(&self) -> usize {
        self.data.chunks.len()
    }

    /// Verlet-list builds so far (0 without a list), for benchmarks.
    pub fn neighbour_builds(&mut self) -> Result<u64> {
        if self.neighbours.is_none() {
            return Ok(0);
        }
        let flag: Vec<u32> = self.read(&self.data.neighbours.flag.clone(), 4)?;
        Ok(flag[3] as u64)
    }

    /// For each array the state texels mirror (buffers.rs StateTexels),
    /// how many spheres' elements differ from the buffers, bit for bit; for
    /// tests.
    pub fn texel_mismatches(&mut self) -> Result<Vec<(&'static str, usize)>> {
        self.settle();
        let Some(t) = &self.data.texels else {
            return Ok(Vec::new());
        };
        let n = self.n as usize;
        let arrays = t.mirrored(&self.data);
        let extent = t.pos_r.texture.size();
        let row_bytes = (16 * extent.width).next_multiple_of(wgpu::COPY_BYTES_PER_ROW_ALIGNMENT);
        let size = row_bytes as u64 * extent.height as u64;
        let device = &self.ctx.device;
        let mut encoder = device.create_command_encoder(&Default::default());
        let copies: Vec<wgpu::Buffer> = arrays
            .iter()
            .map(|(_, texels, _)| {
                let copy = device.create_buffer(&wgpu::BufferDescriptor {
                    label: Some("texels read back"),
                    size,
                    usage: wgpu::BufferUsages::COPY_DST | wgpu::BufferUsages::COPY_SRC,
                    mapped_at_creation: false,
                });
                encoder.copy_texture_to_buffer(
                    texels.texture.as_image_copy(),
                    wgpu::TexelCopyBufferInfo {
                        buffer: &copy,
                        layout: wgpu::TexelCopyBufferLayout {
                            offset: 0,
                            bytes_per_row: Some(row_bytes),
                            rows_per_image: None,
                        },
                    },
                    extent,
                );
                copy
            })
            .collect();
        self.ctx.queue.submit([encoder.finish()]);
        let texels = self
            .ctx
            .read(&copies.iter().map(|c| (c, size)).collect::<Vec<_>>())?;
        let buffers = self.ctx.read(
            &arrays
                .iter()
                .map(|(_, _, b)| (*b, 16 * n as u64))
                .collect::<Vec<_>>(),
        )?;
        let row = buffers::STATE_TEXEL_ROW as usize;
        let at = |i: usize| (i / row) * row_bytes as usize + 16 * (i % row);
        Ok(arrays
            .iter()
            .zip(texels.iter().zip(&buffers))
            .map(|((name, _, _), (t, b))| {
                let differing = (0..n)
                    .filter(|&i| t[at(i)..at(i) + 16] != b[16 * i..16 * i + 16])
                    .count();
                (*name, differing)
            })
            .collect())
    }

    /// Submits what is recorded and reads `count` elements of type `T`
    /// from the start of a buffer.
    fn read<T: Pod>(&mut self, buffer: &wgpu::Buffer, count: usize) -> Result<Vec<T>> {
        self.submit();
        let size = (count * std::mem::size_of::<T>()) as u64;
        let mut parts = self.ctx.read(&[(buffer, size)])?;
        Ok(cast(&parts.remove(0)))
    }

    /// A row table (one buffer per row chunk, `per_row` elements a row)
    /// read whole, in slot order.
    fn read_rows<T: Pod>(&mut self, parts: &[wgpu::Buffer], per_row: usize) -> Result<Vec<T>> {
        self.submit();
        let sized: Vec<(&wgpu::Buffer, u64)> = parts
            .iter()
            .zip(&self.data.chunks)
            .map(|(b, c)| {
                (
                    b,
                    (c.count as usize * per_row * std::mem::size_of::<T>()) as u64,
                )
            })
            .collect();
        let bytes: Vec<u8> = self.ctx.read(&sized)?.concat();
        Ok(cast(&bytes))
    }

    fn time_s(&self) -> f64 {
        (self.step_index + self.unrecorded_steps as u64) as f64 * self.dt_s
    }

    /// The scenario id of the sphere in each slot.
    fn ids(&mut self) -> Result<Vec<u32>> {
        let id_of = self.data.spheres.id_of.clone();
        self.read(&id_of, self.n as usize)
    }

    /// Forces on every sphere, in id order (for tests against the CPU engine).
    pub fn forces_n(&mut self) -> Result<Vec<Vec3>> {
        self.settle();
        let ids = self.ids()?;
        let f: Vec<[f32; 4]> = self.read(&self.data.loads.force_e.clone(), self.n as usize)?;
        let mut forces = vec![Vec3::zeros(); f.len()];
        for (slot, v) in f.iter().enumerate() {
            forces[ids[slot] as usize] = Vec3::new(v[0] as f64, v[1] as f64, v[2] as f64);
        }
        Ok(forces)
    }

    /// Sphere–sphere contacts as id pairs (i, j), i < j, from the history
    /// slots.
    pub fn contact_pairs(&mut self) -> Result<Vec<(usize, usize)>> {
        let rows = self.history_by_id()?;
        let mut pairs: Vec<(usize, usize)> = rows
            .iter()
            .enumerate()
            .flat_map(|(i, row)| row.iter().map(move |&(j, _)| (i, j as usize)))
            .filter(|&(i, j)| i < j)
            .collect();
        pairs.sort_unstable();
        Ok(pairs)
    }

    /// Each sphere's contact partners and tangential displacements by id,
    /// sorted by partner (for tests against the CPU engine).
    pub fn history_by_id(&mut self) -> Result<Vec<Vec<(u32, Vec3)>>> {
        let rows = self.history_rows_by_id()?;
        let slots = self.params.slots as usize;
        Ok(rows
            .iter()
            .map(|row| {
                let mut contacts: Vec<(u32, Vec3)> = row[..slots]
                    .iter()
                    .take_while(|s| s[3] != u32::MAX)
                    .map(|s| (s[3], spring_of(s)))
                    .collect();
                contacts.sort_unstable_by_key(|(p, _)| *p);
                contacts
            })
            .collect())
    }

    /// Each sphere's wall slots of the tangential history (one spring per
    /// wall, in wall order), by id: zero unless the sphere touches that
    /// wall (for tests of the slots' clearing).
    pub fn wall_springs_by_id(&mut self) -> Result<Vec<Vec<Vec3>>> {
        let rows = self.history_rows_by_id()?;
        let slots = self.params.slots as usize;
        Ok(rows
            .iter()
            .map(|row| row[slots..].iter().map(spring_of).collect())
            .collect())
    }

    /// Each sphere's history row (its contact slots, partners renamed to
    /// ids, then its wall slots), in id order.
    fn history_rows_by_id(&mut self) -> Result<Vec<Vec<[u32; 4]>>> {
        let ids = self.ids()?;
        let slots = self.params.slots as usize;
        let stride = slots + self.n_walls();
        let table = self.data.history.slots.clone();
        let history: Vec<[u32; 4]> = self.read_rows(&table, stride)?;
        let mut rows = vec![Vec::new(); self.n as usize];
        for (slot, row) in history.chunks(stride).enumerate() {
            let mut row = row.to_vec();
            for s in row[..slots].iter_mut().take_while(|s| s[3] != u32::MAX) {
                s[3] = ids[s[3] as usize];
            }
            rows[ids[slot] as usize] = row;
        }
        Ok(rows)
    }

    /// Sphere ids per cell of the last grid build, each list sorted.
    pub fn cell_contents(&mut self) -> Result<Vec<Vec<u32>>> {
        let ids = self.ids()?;
        let cells = self.n_cells as usize;
        let n = self.n as usize;
        let (a, b) = (self.data.grid.a.clone(), self.data.grid.b.clone());
        let slots_per_cell: Vec<Vec<u32>> = match self.data.grid.kind {
            GridKind::LinkedList => {
                let heads: Vec<u32> = self.read(&a, cells)?;
                let next: Vec<u32> = self.read(&b, n)?;
                heads
                    .iter()
                    .map(|&head| {
                        let mut members = Vec::new();
                        let mut j = head;
                        while j != u32::MAX && members.len() <= n {
                            members.push(j);
                            j = next[j as usize];
                        }
                        members
                    })
                    .collect()
            }
            // Reordered: cell c holds the slots cell_start[c]..cell_start[c + 1].
            GridKind::Sorted => {
                let start: Vec<u32> = self.read(&a, cells + 1)?;
                (0..cells)
                    .map(|c| (start[c]..start[c + 1]).collect())
                    .collect()
            }
        };
        Ok(slots_per_cell
            .into_iter()
            .map(|slots| {
                let mut members: Vec<u32> = slots.iter().map(|&k| ids[k as usize]).collect();
                members.sort_unstable();
                members
            })
            .collect())
    }

    /// The reduction of the current state (Engine::sample).
    pub(super) fn read_sample(&mut self) -> Result<Sample> {
        // The steps not yet recorded first, and their last second half
        // kick: the reduce must follow them (recorded before them, it summed
        // the previous sample's state).
        self.settle();
        self.record(|e, pass| e.reduce.dispatch(pass));
        self.submit();
        let partials_bytes = reduce::PARTIAL_BYTES * self.reduce.n_blocks as u64;
        let parts = self.ctx.read(&[
            (&self.reduce.partials, partials_bytes),
            (&self.data.loads.overflow, 8),
            (&self.data.neighbours.flag, 16),
        ])?;
        let partials: Vec<reduce::GpuPartial> = cast(&parts[0]);
        let overflow: Vec<u32> = cast(&parts[1]);
        let list_flag: Vec<u32> = cast(&parts[2]);
        if self.neighbours.is_some() && list_flag[1] > 0 {
            let sphere = self.ids()?[list_flag[2] as usize];
            return Err(Error::Simulation {
                time_s: self.time_s(),
                message: format!(
                    "up to {} spheres within the Verlet skin of one sphere (sphere {sphere}), more than the GPU list's {} slots",
                    list_flag[1], self.params.verlet_slots
                ),
                fix: "lower run.neighbour_skin_m, or raise run.max_contacts_per_particle (the list has twice its slots, at least 48)".into(),
            });
        }
        if overflow[0] > 0 {
            let sphere = self.ids()?[overflow[1] as usize];
            let slots = self.params.slots;
            return Err(Error::Simulation {
                time_s: self.time_s(),
                message: format!(
                    "up to {} contacts on one sphere (sphere {} among those over), more than the {slots} history slots",
                    overflow[0], sphere
                ),
                fix: format!(
                    "raise run.max_contacts_per_particle to at least {}",
                    overflow[0]
                ),
            });
        }
        let mut s = Sample {
            t_s: self.time_s(),
            ..Sample::default()
        };
        let mut pair_ends = 0u64;
        let mut fastest_m_s = 0.0f64;
        for p in &partials {
            fastest_m_s = fastest_m_s.max(p.mass_max[2] as f64);
            s.ke_trans_j += p.energies[0] as f64;
            s.ke_rot_j += p.energies[1] as f64;
            s.pe_grav_j += p.energies[2] as f64;
            s.e_elastic_j += p.energies[3] as f64;
            s.discharged_kg += p.mass_max[0] as f64;
            s.overlap_max_rel = s.overlap_max_rel.max(p.mass_max[1] as f64);
            pair_ends += p.tallies[0] as u64;
            s.n_wall_contacts += p.tallies[1] as u64;
            s.n_spheres += p.tallies[2] as u64;
            s.n_lost += p.tallies[3] as u64;
        }
        s.n_contacts = pair_ends / 2;
        self.fastest_m_s = Some((self.step_index, fastest_m_s));
        Ok(s)
    }

    /// The active spheres by id (Engine::spheres).
    pub(super) fn read_spheres(&mut self) -> Result<Vec<(usize, Sphere)>> {
        let n = self.n as usize;
        self.settle();
        let s = &self.data.spheres;
        let vec4s = 16 * n as u64;
        let parts = self.ctx.read(&[
            (&s.pos_r, vec4s),
            (&s.vel_im, vec4s),
            (&s.omega_ii, vec4s),
            (&s.cell_status, vec4s),
            (&s.id_of, 4 * n as u64),
        ])?;
        let pos: Vec<[f32; 4]> = cast(&parts[0]);
        let vel: Vec<[f32; 4]> = cast(&parts[1]);
        let omega: Vec<[f32; 4]> = cast(&parts[2]);
        let cell_status: Vec<[i32; 4]> = cast(&parts[3]);
        let ids: Vec<u32> = cast(&parts[4]);
        let frame = CellFrame::new(&self.params);
        let v3 = |v: &[f32; 4]| Vec3::new(v[0] as f64, v[1] as f64, v[2] as f64);
        let mut spheres: Vec<(usize, Sphere)> = (0..n)
            .filter(|&k| super::params::status_of(cell_status[k][3]) == 0)
            .map(|k| {
                (
                    ids[k] as usize,
                    Sphere {
                        position_m: frame.join(&cell_status[k], &pos[k]),
                        radius_m: pos[k][3] as f64,
                        velocity_m_s: v3(&vel[k]),
                        angular_velocity_rad_s: v3(&omega[k]),
                    },
                )
            })
            .collect();
        spheres.sort_unstable_by_key(|(id, _)| *id);
        Ok(spheres)
    }
}

//! Host side of shaders/contacts.wgsl: the force pass of the DEM laws, with
//! a bind group and a pipeline per row chunk (buffers.rs `RowChunk`),
//! dispatched in turn.

use super::buffers::GpuData;
use super::context::GpuContext;
use super::dispatch::dispatch;
use super::kernel::{state_kernel_source, Binding, KernelFamily, TexelUse};
use crate::error::GpuError;
use crate::scenario::GridKind;

pub struct WgContacts {
    /// [c]: the pass over chunk c's spheres, and how many there are.
    compute_loads: Vec<(wgpu::ComputePipeline, u32)>,
    /// [c]: the history and Verlet-list rows of chunk c.
    bind_groups: Vec<wgpu::BindGroup>,
}

impl WgContacts {
    /// `law`: the contact law's code (GpuParams::law); `verlet`:
    /// whether the engine keeps a Verlet list (GpuParams::sizes[3] > 0).
    pub fn new(ctx: &GpuContext, data: &GpuData, law: u32, verlet: bool) -> Result<Self, GpuError> {
        use Binding::*;
        let bindings = vec![
            Read, Read, Read, Read, Read, Read, Read, Read, ReadWrite, ReadWrite, ReadWrite,
            ReadWrite, ReadWrite, Read, Read, Read,
        ];
        let (family, views) = KernelFamily::over_state(
            &ctx.device,
            state_kernel_source!("contacts"),
            bindings,
            data.texels.as_ref(),
            |t| {
                use TexelUse::{Read, Write};
                vec![
                    (&t.pos_r, Read),
                    (&t.cell_status, Read),
                    (&t.vel_im, Read),
                    (&t.omega_ii, Read),
                    (&t.force_e, Write),
                    (&t.torque_o, Write),
                ]
            },
        )?;
        let sorted = (data.grid.kind == GridKind::Sorted) as u32 as f64;
        let verlet = verlet as u32 as f64;
        let (l, h, g) = (&data.loads, &data.history, &data.grid);
        let bind_groups = (0..data.chunks.len())
            .map(|c| {
                family.bind_with_texels(
                    &ctx.device,
                    &data.bindings(&[
                        &g.a,
                        &g.b,
                        &data.walls,
                        &h.slots[c],
                        &l.force_e,
                        &l.torque_o,
                        &l.counts,
                        &l.overflow,
                        &data.neighbours.list[c],
                        &data.neighbours.count,
                        &data.neighbours.near_walls,
                    ]),
                    &views,
                )
            })
            .collect();
        Ok(WgContacts {
            compute_loads: data
                .chunks
                .iter()
                .map(|c| {
                    let mut constants = vec![
                        ("GRID_SORTED", sorted),
                        ("CONTACT_LAW", law as f64),
                        ("VERLET_LIST", verlet),
                        ("CHUNK_FIRST", c.first as f64),
                        ("CHUNK_COUNT", c.count as f64),
                    ];
                    constants.extend(data.wall_constants());
                    let pipeline = family.pipeline(&ctx.device, "compute_loads", &constants)?;
                    Ok((pipeline, c.count))
                })
                .collect::<Result<_, GpuError>>()?,
            bind_groups,
        })
    }

    /// Forces, the history advanced in place.
    pub fn compute_loads(&self, pass: &mut wgpu::ComputePass) {
        for ((pipeline, count), group) in self.compute_loads.iter().zip(&self.bind_groups) {
            dispatch(pass, pipeline, group, *count, 64);
        }
    }
}

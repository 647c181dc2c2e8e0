//! Host side of shaders/contacts.wgsl: the force pass of the DEM laws, with
//! one bind group per direction of the history double buffer.

use super::buffers::GpuData;
use super::context::{GpuContext, GpuError};
use super::kernel::{dispatch, Binding, KernelFamily};
use crate::scenario::GridKind;

pub struct WgContacts {
    compute_loads: wgpu::ComputePipeline,
    /// [k]: reads history table k, writes table 1 − k.
    bind_groups: [wgpu::BindGroup; 2],
}

impl WgContacts {
    /// `law`: the contact law's code (GpuParams::switches[0]).
    pub fn new(ctx: &GpuContext, data: &GpuData, law: u32) -> Result<Self, GpuError> {
        use Binding::*;
        let family = KernelFamily::new(
            &ctx.device,
            "contacts",
            include_str!("../../../shaders/contacts.wgsl"),
            &[
                Read, Read, Read, Read, Read, Read, Read, Read, Read, Read, ReadWrite, ReadWrite,
                ReadWrite, ReadWrite, ReadWrite, ReadWrite, Read, Read, Read,
            ],
        )?;
        let sorted = (data.grid.kind == GridKind::Sorted) as u32 as f64;
        let (l, h, g) = (&data.loads, &data.history, &data.grid);
        let bind = |k: usize| {
            family.bind(
                &ctx.device,
                &data.bindings(&[
                    &g.a,
                    &g.b,
                    &data.walls,
                    &h.partners[k],
                    &h.shear[k],
                    &h.partners[1 - k],
                    &h.shear[1 - k],
                    &l.force_e,
                    &l.torque_o,
                    &l.counts,
                    &l.overflow,
                    &data.neighbours.list,
                    &data.neighbours.count,
                    &data.neighbours.near_walls,
                ]),
            )
        };
        Ok(WgContacts {
            compute_loads: family.pipeline(
                &ctx.device,
                "compute_loads",
                &[("GRID_SORTED", sorted), ("CONTACT_LAW", law as f64)],
            )?,
            bind_groups: [bind(0), bind(1)],
        })
    }

    /// Forces from history table `read` into table 1 − `read`.
    pub fn compute_loads(&self, pass: &mut wgpu::ComputePass, n: u32, read: usize) {
        dispatch(pass, &self.compute_loads, &self.bind_groups[read], n, 64);
    }
}

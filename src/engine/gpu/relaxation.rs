//! Host side of shaders/relaxation.wgsl: position Verlet and the Jacobi
//! relaxation of overlaps.

use super::buffers::GpuData;
use super::context::GpuContext;
use super::dispatch::dispatch;
use super::kernel::{Binding, KernelFamily};
use crate::error::GpuError;
use crate::scenario::GridKind;

pub struct WgRelaxation {
    predict: wgpu::ComputePipeline,
    corrections: wgpu::ComputePipeline,
    apply: wgpu::ComputePipeline,
    finish: wgpu::ComputePipeline,
    bind_group: wgpu::BindGroup,
}

impl WgRelaxation {
    pub fn new(ctx: &GpuContext, data: &GpuData) -> Result<Self, GpuError> {
        use Binding::*;
        let family = KernelFamily::new(
            &ctx.device,
            "relaxation",
            include_str!("../../../shaders/relaxation.wgsl"),
            &[
                Read, ReadWrite, ReadWrite, ReadWrite, ReadWrite, Read, Read, Read, ReadWrite,
                ReadWrite, ReadWrite, ReadWrite,
            ],
        )?;
        let sorted = (data.grid.kind == GridKind::Sorted) as u32 as f64;
        let mut constants = vec![("GRID_SORTED", sorted)];
        constants.extend(data.wall_constants());
        let s = &data.spheres;
        let pipeline = |entry| family.pipeline(&ctx.device, entry, &constants);
        Ok(WgRelaxation {
            predict: pipeline("predict")?,
            corrections: pipeline("corrections")?,
            apply: pipeline("apply")?,
            finish: pipeline("finish")?,
            bind_group: family.bind(
                &ctx.device,
                &data.bindings(&[
                    &data.grid.a,
                    &data.grid.b,
                    &data.walls,
                    &s.previous,
                    &s.correction,
                    &data.loads.torque_o,
                    &data.loads.counts,
                ]),
            ),
        })
    }

    pub fn predict(&self, pass: &mut wgpu::ComputePass, n: u32) {
        dispatch(pass, &self.predict, &self.bind_group, n, 64);
    }

    /// Overlap displacements, contact counts and overlaps at the current
    /// positions (also the tally after the last iteration).
    pub fn corrections(&self, pass: &mut wgpu::ComputePass, n: u32) {
        dispatch(pass, &self.corrections, &self.bind_group, n, 64);
    }

    pub fn apply(&self, pass: &mut wgpu::ComputePass, n: u32) {
        dispatch(pass, &self.apply, &self.bind_group, n, 64);
    }

    pub fn finish(&self, pass: &mut wgpu::ComputePass, n: u32) {
        dispatch(pass, &self.finish, &self.bind_group, n, 64);
    }
}

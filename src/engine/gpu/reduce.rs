//! Host side of shaders/reduce.wgsl: per-workgroup partial sums of the
//! series columns, added on the host in f64.

use bytemuck::{Pod, Zeroable};

use super::buffers::{zeroed, GpuData};
use super::context::GpuContext;
use super::dispatch::groups;
use super::kernel::{Binding, KernelFamily};
use crate::error::GpuError;

const BLOCK: u32 = 256;

/// Mirrors `Partial` in reduce.wgsl.
#[repr(C)]
#[derive(Debug, Clone, Copy, Pod, Zeroable)]
pub struct GpuPartial {
    /// Translational, rotational kinetic, gravitational, elastic energy (J).
    pub energies: [f32; 4],
    /// Discharged mass (kg), largest overlap ratio, largest speed (m/s),
    /// unused.
    pub mass_max: [f32; 4],
    /// Sphere–sphere contact ends, wall contacts, active, lost.
    pub tallies: [u32; 4],
}

const _: () = assert!(std::mem::size_of::<GpuPartial>() == 48);

pub struct WgReduce {
    reduce: wgpu::ComputePipeline,
    bind_group: wgpu::BindGroup,
    pub partials: wgpu::Buffer,
    pub n_blocks: u32,
}

impl WgReduce {
    pub fn new(ctx: &GpuContext, data: &GpuData, n: u32) -> Result<Self, GpuError> {
        use Binding::*;
        let family = KernelFamily::new(
            &ctx.device,
            "reduce",
            include_str!("../../../shaders/reduce.wgsl"),
            &[Read, Read, Read, Read, Read, Read, Read, Read, ReadWrite],
        )?;
        let n_blocks = n.div_ceil(BLOCK);
        let partials = zeroed(ctx, "partials", 48 * n_blocks as u64);
        let l = &data.loads;
        Ok(WgReduce {
            reduce: family.pipeline(&ctx.device, "reduce", &[])?,
            bind_group: family.bind(
                &ctx.device,
                &data.bindings(&[&l.force_e, &l.torque_o, &l.counts, &partials]),
            ),
            partials,
            n_blocks,
        })
    }

    pub fn dispatch(&self, pass: &mut wgpu::ComputePass) {
        let (x, y) = groups(self.n_blocks * BLOCK, BLOCK);
        pass.set_pipeline(&self.reduce);
        pass.set_bind_group(0, &self.bind_group, &[]);
        pass.dispatch_workgroups(x, y, 1);
    }
}

//! Host side of shaders/integrate.wgsl: the two velocity-Verlet half steps.

use super::buffers::GpuData;
use super::context::{GpuContext, GpuError};
use super::kernel::{dispatch, Binding, KernelFamily};

pub struct WgIntegrate {
    first_half: wgpu::ComputePipeline,
    second_half: wgpu::ComputePipeline,
    bind_group: wgpu::BindGroup,
}

impl WgIntegrate {
    pub fn new(ctx: &GpuContext, data: &GpuData) -> Result<Self, GpuError> {
        use Binding::*;
        let family = KernelFamily::new(
            &ctx.device,
            "integrate",
            include_str!("../../../shaders/integrate.wgsl"),
            &[
                Read, ReadWrite, ReadWrite, ReadWrite, ReadWrite, Read, Read, Read, ReadWrite,
            ],
        )?;
        Ok(WgIntegrate {
            first_half: family.pipeline(&ctx.device, "first_half", &[])?,
            second_half: family.pipeline(&ctx.device, "second_half", &[])?,
            bind_group: family.bind(
                &ctx.device,
                &data.bindings(&[
                    &data.loads.force_e,
                    &data.loads.torque_o,
                    &data.neighbours.built_at,
                    &data.neighbours.flag,
                ]),
            ),
        })
    }

    /// Half kick, drift, removal of escaped spheres, the Verlet skin test.
    pub fn first_half(&self, pass: &mut wgpu::ComputePass, n: u32) {
        dispatch(pass, &self.first_half, &self.bind_group, n, 64);
    }

    /// Half kick with the new forces.
    pub fn second_half(&self, pass: &mut wgpu::ComputePass, n: u32) {
        dispatch(pass, &self.second_half, &self.bind_group, n, 64);
    }
}

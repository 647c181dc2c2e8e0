//! Host side of shaders/integrate.wgsl: a step's kicks and drift, and the
//! second half kick alone.

use super::buffers::GpuData;
use super::context::{GpuContext, GpuError};
use super::kernel::{dispatch, Binding, KernelFamily};

pub struct WgIntegrate {
    /// Indexed by whether the last step's second half kick is pending.
    kick_and_drift: [wgpu::ComputePipeline; 2],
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
            kick_and_drift: [
                family.pipeline(
                    &ctx.device,
                    "kick_and_drift",
                    &[("SECOND_HALF_PENDING", 0.0)],
                )?,
                family.pipeline(
                    &ctx.device,
                    "kick_and_drift",
                    &[("SECOND_HALF_PENDING", 1.0)],
                )?,
            ],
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

    /// The last step's second half kick when `pending`, this step's first
    /// half kick, drift, removal of escaped spheres, the Verlet skin test.
    pub fn kick_and_drift(&self, pass: &mut wgpu::ComputePass, n: u32, pending: bool) {
        let pipeline = &self.kick_and_drift[pending as usize];
        dispatch(pass, pipeline, &self.bind_group, n, 64);
    }

    /// The second half kick alone, with the new forces.
    pub fn second_half(&self, pass: &mut wgpu::ComputePass, n: u32) {
        dispatch(pass, &self.second_half, &self.bind_group, n, 64);
    }
}

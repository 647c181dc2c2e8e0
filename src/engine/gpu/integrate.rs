//! Host side of shaders/integrate.wgsl: a step's kicks and drift, and the
//! second half kick alone.

use super::buffers::GpuData;
use super::context::GpuContext;
use super::dispatch::dispatch;
use super::kernel::{state_kernel_source, Binding, KernelFamily, TexelUse};
use crate::error::GpuError;
use crate::scenario::GridKind;

pub struct WgIntegrate {
    /// Indexed by whether the last step's second half kick is pending.
    kick_and_drift: [wgpu::ComputePipeline; 2],
    second_half: wgpu::ComputePipeline,
    bind_group: wgpu::BindGroup,
}

impl WgIntegrate {
    /// `verlet`: DEM with a Verlet list, whose rebuild the drift plans.
    pub fn new(ctx: &GpuContext, data: &GpuData, verlet: bool) -> Result<Self, GpuError> {
        use Binding::*;
        let bindings = vec![
            Read, ReadWrite, ReadWrite, ReadWrite, ReadWrite, Read, Read, Read, ReadWrite,
            ReadWrite,
        ];
        let (family, views) = KernelFamily::over_state(
            &ctx.device,
            state_kernel_source!("integrate"),
            bindings,
            data.texels.as_ref(),
            |t| {
                use TexelUse::{Read, ReadWrite};
                vec![
                    (&t.pos_r, ReadWrite),
                    (&t.cell_status, ReadWrite),
                    (&t.vel_im, ReadWrite),
                    (&t.omega_ii, ReadWrite),
                    (&t.force_e, Read),
                    (&t.torque_o, Read),
                    (&t.built_at, Read),
                ]
            },
        )?;
        // The sorted grid's reorder reads the positions' and velocities'
        // buffers.
        let sorted = data.grid.kind == GridKind::Sorted;
        let motion_buffers = ("MOTION_BUFFERS", sorted as u8 as f64);
        let variant = |pending: bool| {
            let constants = [
                ("SECOND_HALF_PENDING", pending as u8 as f64),
                ("PLAN_REBUILD", verlet as u8 as f64),
                motion_buffers,
            ];
            family.pipeline(&ctx.device, "kick_and_drift", &constants)
        };
        Ok(WgIntegrate {
            kick_and_drift: [variant(false)?, variant(true)?],
            second_half: family.pipeline(&ctx.device, "second_half", &[motion_buffers])?,
            bind_group: family.bind_with_texels(
                &ctx.device,
                &data.bindings(&[
                    &data.loads.force_e,
                    &data.loads.torque_o,
                    &data.neighbours.built_at,
                    &data.neighbours.flag,
                    &data.neighbours.rebuild_dispatch,
                ]),
                &views,
            ),
        })
    }

    /// The last step's second half kick when `pending`, this step's first
    /// half kick, drift, removal of escaped spheres, the Verlet skin test
    /// and the plan of this step's rebuild.
    pub fn kick_and_drift(&self, pass: &mut wgpu::ComputePass, n: u32, pending: bool) {
        let pipeline = &self.kick_and_drift[pending as usize];
        dispatch(pass, pipeline, &self.bind_group, n, 64);
    }

    /// The second half kick alone, with the new forces.
    pub fn second_half(&self, pass: &mut wgpu::ComputePass, n: u32) {
        dispatch(pass, &self.second_half, &self.bind_group, n, 64);
    }
}

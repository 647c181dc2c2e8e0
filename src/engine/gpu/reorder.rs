//! Host side of shaders/reorder.wgsl: moves the sphere state into the order
//! of the counting sort (the sorted grid's last stage).

use super::buffers::GpuData;
use super::context::GpuContext;
use super::dispatch::dispatch;
use super::kernel::{state_kernel_source, Binding, KernelFamily, TexelUse};
use crate::error::GpuError;

pub struct WgReorder {
    permute_state: wgpu::ComputePipeline,
    copy_back_state: wgpu::ComputePipeline,
    bind_group: wgpu::BindGroup,
}

impl WgReorder {
    /// `relaxation`: whether the model keeps previous positions (the DEM
    /// laws hold a placeholder there).
    pub fn new(ctx: &GpuContext, data: &GpuData, relaxation: bool) -> Result<Self, GpuError> {
        use Binding::*;
        let mut bindings = vec![Read, Read];
        bindings.extend([ReadWrite; 13]);
        let (family, views) = KernelFamily::over_state(
            &ctx.device,
            state_kernel_source!("reorder"),
            bindings,
            data.texels.as_ref(),
            |t| {
                let write = TexelUse::Write;
                vec![
                    (&t.pos_r, write),
                    (&t.cell_status, write),
                    (&t.vel_im, write),
                    (&t.omega_ii, write),
                ]
            },
        )?;
        let c = data
            .grid
            .copies
            .as_ref()
            .expect("sorted grid has reorder copies");
        let s = &data.spheres;
        let constants = [("RELAXATION", relaxation as u32 as f64)];
        Ok(WgReorder {
            permute_state: family.pipeline(&ctx.device, "permute_state", &constants)?,
            copy_back_state: family.pipeline(&ctx.device, "copy_back_state", &constants)?,
            bind_group: family.bind_with_texels(
                &ctx.device,
                &[
                    &data.params,
                    &data.grid.b,
                    &c.rank,
                    &s.pos_r,
                    &s.vel_im,
                    &s.omega_ii,
                    &s.cell_status,
                    &s.previous,
                    &s.id_of,
                    &c.pos_r,
                    &c.vel_im,
                    &c.omega_ii,
                    &c.cell_status,
                    &c.previous,
                    &c.id_of,
                ],
                &views,
            ),
        })
    }

    /// Permutes the state (and fills `rank`, which the history needs).
    pub fn permute(&self, pass: &mut wgpu::ComputePass, n: u32) {
        dispatch(pass, &self.permute_state, &self.bind_group, n, 64);
    }

    pub fn copy_back(&self, pass: &mut wgpu::ComputePass, n: u32) {
        dispatch(pass, &self.copy_back_state, &self.bind_group, n, 64);
    }
}

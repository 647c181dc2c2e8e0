//! Host side of shaders/neighbours.wgsl: the Verlet list of the DEM models
//! on the linked-list grid (see there). The sorted grid reorders the spheres
//! at every build and the relaxation model moves them within a step, so
//! both keep the grid rebuilt every step (a skin of 0).

use super::buffers::GpuData;
use super::context::{GpuContext, GpuError};
use super::kernel::{dispatch, Binding, KernelFamily};

pub struct WgNeighbours {
    check_skin: wgpu::ComputePipeline,
    build_list: wgpu::ComputePipeline,
    finish_build: wgpu::ComputePipeline,
    bind_group: wgpu::BindGroup,
}

impl WgNeighbours {
    pub fn new(ctx: &GpuContext, data: &GpuData) -> Result<Self, GpuError> {
        use Binding::*;
        let family = KernelFamily::new(
            &ctx.device,
            "neighbours",
            include_str!("../../../shaders/neighbours.wgsl"),
            &[
                Read, Read, Read, Read, Read, Read, Read, ReadWrite, ReadWrite, ReadWrite,
                ReadWrite,
            ],
        )?;
        let l = &data.neighbours;
        Ok(WgNeighbours {
            check_skin: family.pipeline(&ctx.device, "check_skin", &[])?,
            build_list: family.pipeline(&ctx.device, "build_list", &[])?,
            finish_build: family.pipeline(&ctx.device, "finish_build", &[])?,
            bind_group: family.bind(
                &ctx.device,
                &data.bindings(&[
                    &data.grid.a,
                    &data.grid.b,
                    &l.list,
                    &l.count,
                    &l.built_at,
                    &l.flag,
                ]),
            ),
        })
    }

    /// Raises the rebuild flag if a sphere moved more than half the skin.
    pub fn check(&self, pass: &mut wgpu::ComputePass, n_spheres: u32) {
        dispatch(pass, &self.check_skin, &self.bind_group, n_spheres, 64);
    }

    /// Lists every sphere's neighbours from the grid, if the flag is up,
    /// and lowers it.
    pub fn build(&self, pass: &mut wgpu::ComputePass, n_spheres: u32) {
        dispatch(pass, &self.build_list, &self.bind_group, n_spheres, 64);
        dispatch(pass, &self.finish_build, &self.bind_group, 1, 1);
    }
}

//! Host side of shaders/neighbours.wgsl: the Verlet list of the DEM models
//! on the linked-list grid (see there). The sorted grid reorders the spheres
//! at every build and the relaxation model moves them within a step, so
//! both keep the grid rebuilt every step (a skin of 0).

use super::buffers::{zeroed, GpuData};
use super::context::{GpuContext, GpuError};
use super::kernel::{dispatch, dispatch_indirect, Binding, KernelFamily};

pub struct WgNeighbours {
    /// [c]: the build over row chunk c (buffers.rs `RowChunk`).
    build_list: Vec<wgpu::ComputePipeline>,
    plan_rebuild: wgpu::ComputePipeline,
    note_near_walls: wgpu::ComputePipeline,
    bind_group: wgpu::BindGroup,
    /// As `bind_group` with a stand-in for the dispatch arguments (a
    /// dispatch may not read its own arguments buffer as storage), one per
    /// row chunk (buffers.rs `RowChunk`).
    build_bind_groups: Vec<wgpu::BindGroup>,
    rebuild_dispatch: wgpu::Buffer,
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
                ReadWrite, ReadWrite, Read, ReadWrite,
            ],
        )?;
        let l = &data.neighbours;
        let bind = |dispatch_args: &wgpu::Buffer, c: usize| {
            family.bind(
                &ctx.device,
                &data.bindings(&[
                    &data.grid.a,
                    &data.grid.b,
                    &l.list[c],
                    &l.count,
                    &l.built_at,
                    &l.flag,
                    dispatch_args,
                    &data.walls,
                    &l.near_walls,
                ]),
            )
        };
        let stand_in = zeroed(ctx, "rebuild dispatch stand-in", 48);
        Ok(WgNeighbours {
            build_list: data
                .chunks
                .iter()
                .map(|c| {
                    let range = [
                        ("CHUNK_FIRST", c.first as f64),
                        ("CHUNK_COUNT", c.count as f64),
                    ];
                    family.pipeline(&ctx.device, "build_list", &range)
                })
                .collect::<Result<_, _>>()?,
            plan_rebuild: family.pipeline(&ctx.device, "plan_rebuild", &[])?,
            note_near_walls: family.pipeline(&ctx.device, "note_near_walls", &[])?,
            bind_group: bind(&l.rebuild_dispatch, 0),
            build_bind_groups: (0..data.chunks.len()).map(|c| bind(&stand_in, c)).collect(),
            rebuild_dispatch: l.rebuild_dispatch.clone(),
        })
    }

    /// Decides on the device whether this step rebuilds (the drift raised
    /// the flag: a sphere moved more than half the skin): the rebuild
    /// kernels' dispatch arguments become full or empty.
    pub fn plan(&self, pass: &mut wgpu::ComputePass) {
        dispatch(pass, &self.plan_rebuild, &self.bind_group, 1, 1);
    }

    /// The arguments of a per-sphere (offset 0) and a per-cell (offset 12)
    /// rebuild kernel.
    pub fn rebuild_dispatch(&self) -> &wgpu::Buffer {
        &self.rebuild_dispatch
    }

    /// The walls near each sphere from the build positions alone (after a
    /// checkpoint restored the list: the bits are not saved).
    pub fn note_near_walls(&self, pass: &mut wgpu::ComputePass, n: u32) {
        dispatch(pass, &self.note_near_walls, &self.bind_group, n, 64);
    }

    /// Lists every sphere's neighbours from the grid, on a rebuilding step:
    /// once per row chunk, each with its own arguments (after the per-sphere
    /// and per-cell ones, 12 bytes each).
    pub fn build(&self, pass: &mut wgpu::ComputePass) {
        let chunks = self.build_list.iter().zip(&self.build_bind_groups);
        for (c, (pipeline, group)) in chunks.enumerate() {
            let offset = 24 + 12 * c as u64;
            dispatch_indirect(pass, pipeline, group, &self.rebuild_dispatch, offset);
        }
    }
}

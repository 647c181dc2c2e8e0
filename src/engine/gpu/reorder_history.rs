//! Host side of shaders/reorder_history.wgsl: moves the tangential history
//! into the order of the counting sort, renaming partners, and the contact
//! counts with it.

use super::buffers::GpuData;
use super::context::GpuContext;
use super::dispatch::dispatch;
use super::kernel::{Binding, KernelFamily};
use crate::error::GpuError;

pub struct WgReorderHistory {
    permute_history: wgpu::ComputePipeline,
    copy_back_history: wgpu::ComputePipeline,
    bind_group: wgpu::BindGroup,
}

impl WgReorderHistory {
    pub fn new(ctx: &GpuContext, data: &GpuData) -> Result<Self, GpuError> {
        use Binding::*;
        let family = KernelFamily::new(
            &ctx.device,
            "reorder_history",
            include_str!("../../../shaders/reorder_history.wgsl"),
            &[Read, Read, Read, ReadWrite, ReadWrite, ReadWrite, ReadWrite],
        )?;
        let c = data
            .grid
            .copies
            .as_ref()
            .expect("sorted grid has reorder copies");
        let h = &data.history;
        let bind_group = family.bind(
            &ctx.device,
            &[
                &data.params,
                &data.grid.b,
                &c.rank,
                // One row chunk: buffers.rs refuses the sorted grid with
                // more.
                &h.slots[0],
                &c.history,
                &data.loads.counts,
                &c.counts,
            ],
        );
        Ok(WgReorderHistory {
            permute_history: family.pipeline(&ctx.device, "permute_history", &[])?,
            copy_back_history: family.pipeline(&ctx.device, "copy_back_history", &[])?,
            bind_group,
        })
    }

    /// Reorders the history table (after the state's permute, for `rank`).
    pub fn reorder(&self, pass: &mut wgpu::ComputePass, n: u32) {
        dispatch(pass, &self.permute_history, &self.bind_group, n, 64);
        dispatch(pass, &self.copy_back_history, &self.bind_group, n, 64);
    }
}

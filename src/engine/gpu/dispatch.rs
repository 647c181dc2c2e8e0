//! Dispatch in two dimensions, so that no dimension exceeds the device's
//! 65,535 workgroups: the counts every kernel family and every buffer
//! sized in workgroups use.

use std::sync::atomic::{AtomicU32, Ordering};

/// Workgroups per dispatch row; larger counts spill into the y dimension
/// (see `thread_index` in common.wgsl).
pub const MAX_GROUPS_PER_DIMENSION: u32 = 65_535;

/// The workgroups per dimension a dispatch may use: the device limit, or
/// less where `GROUPS_PER_DIMENSION_VARIABLE` asks (GpuContext::new sets
/// it), so that the 2D dispatches that only sizes past 4.19e6 threads
/// need are tested at small N.
static GROUPS_PER_DIMENSION: AtomicU32 = AtomicU32::new(MAX_GROUPS_PER_DIMENSION);

/// `TALUS_GPU_GROUPS_PER_DIMENSION`: a lower per-dimension limit (1 to
/// 65 535), for tests of the 2D dispatch paths.
pub const GROUPS_PER_DIMENSION_VARIABLE: &str = "TALUS_GPU_GROUPS_PER_DIMENSION";

pub fn set_groups_per_dimension(most: u32) {
    GROUPS_PER_DIMENSION.store(most.clamp(1, MAX_GROUPS_PER_DIMENSION), Ordering::Relaxed);
}

/// Workgroup counts (x, y) covering `threads` threads of `workgroup` each.
pub fn groups(threads: u32, workgroup: u32) -> (u32, u32) {
    let n = threads.div_ceil(workgroup).max(1);
    let x = n.min(GROUPS_PER_DIMENSION.load(Ordering::Relaxed));
    (x, n.div_ceil(x))
}

/// A dispatch whose workgroup counts the device wrote into `args` at
/// `offset` (bytes): zero workgroups cost a command, not a pass over the
/// spheres.
pub fn dispatch_indirect(
    pass: &mut wgpu::ComputePass,
    pipeline: &wgpu::ComputePipeline,
    bind_group: &wgpu::BindGroup,
    args: &wgpu::Buffer,
    offset: u64,
) {
    pass.set_pipeline(pipeline);
    pass.set_bind_group(0, bind_group, &[]);
    pass.dispatch_workgroups_indirect(args, offset);
}

pub fn dispatch(
    pass: &mut wgpu::ComputePass,
    pipeline: &wgpu::ComputePipeline,
    bind_group: &wgpu::BindGroup,
    threads: u32,
    workgroup: u32,
) {
    let (x, y) = groups(threads, workgroup);
    pass.set_pipeline(pipeline);
    pass.set_bind_group(0, bind_group, &[]);
    pass.dispatch_workgroups(x, y, 1);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dispatch_never_exceeds_the_per_dimension_limit() {
        assert_eq!(groups(1, 64), (1, 1));
        assert_eq!(groups(64 * 65_535, 64), (65_535, 1));
        let (x, y) = groups(100_000_000, 64);
        assert!(x <= MAX_GROUPS_PER_DIMENSION && y <= MAX_GROUPS_PER_DIMENSION);
        assert!(x as u64 * y as u64 * 64 >= 100_000_000);
    }
}

// Counting sort of spheres by cell: histogram into cell_start[c] (atomic),
// exclusive prefix sum (prefix_sum.wgsl) turns counts into offsets, then
// scatter through a copy of the offsets (`init_cursor`, `cursor`); then
// reorder.wgsl moves the sphere data into that order. Removed spheres go to
// an extra bin after the last cell, so `order` covers every slot. Mirrors
// engine/cpu/grid.rs; the order within a cell depends on thread timing, the
// set does not.

// Its globals are declared by its binding table (src/engine/gpu/grid_sorted.rs):
// names, types and access modes there.

// A private copy, set first thing by each entry point: see common.wgsl.
var<private> params: Params;

@compute @workgroup_size(64)
fn clear_counts(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    params = params_buffer;
    let c = thread_index(gid, groups);
    if (c <= params.n_cells + 1u) {
        atomicStore(&cell_start[c], 0u);
    }
}

// The bin of slot i: its cell, or the extra bin of removed spheres.
fn bin(i: u32) -> u32 {
    if (status_of(cell_status[i].w) != ACTIVE) {
        return params.n_cells;
    }
    return grid_cell(params, cell_status[i].xyz);
}

@compute @workgroup_size(64)
fn histogram(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    params = params_buffer;
    let i = thread_index(gid, groups);
    if (i >= params.n_spheres) {
        return;
    }
    atomicAdd(&cell_start[bin(i)], 1u);
}

@compute @workgroup_size(64)
fn init_cursor(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    params = params_buffer;
    let c = thread_index(gid, groups);
    if (c <= params.n_cells) {
        atomicStore(&cursor[c], atomicLoad(&cell_start[c]));
    }
}

@compute @workgroup_size(64)
fn scatter(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    params = params_buffer;
    let i = thread_index(gid, groups);
    if (i >= params.n_spheres) {
        return;
    }
    order[atomicAdd(&cursor[bin(i)], 1u)] = i;
}

// The seed paper's grid: per-cell linked lists, built in one pass with
// atomicExchange on the cell heads (the 2007 paper needed one render pass
// per sphere in the fullest cell). Mirrors engine/cpu/grid.rs; the order
// within a list depends on thread timing, the set does not.

// Its globals are declared by its binding table (src/engine/gpu/grid_linked_list.rs):
// names, types and access modes there.

// A private copy, set first thing by each entry point: see common.wgsl.
var<private> params: Params;
// With a Verlet list both kernels are dispatched indirectly, with no
// workgroups on the steps that do not rebuild it (neighbours.wgsl).

@compute @workgroup_size(64)
fn clear_heads(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    params = params_buffer;
    let c = thread_index(gid, groups);
    if (c < params.n_cells) {
        atomicStore(&heads[c], NO_PARTNER);
    }
}

@compute @workgroup_size(64)
fn insert(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    params = params_buffer;
    let i = thread_index(gid, groups);
    if (i >= params.n_spheres || status_of(cell_status[i].w) != ACTIVE) {
        return;
    }
    next[i] = atomicExchange(&heads[grid_cell(params, cell_status[i].xyz)], i);
}

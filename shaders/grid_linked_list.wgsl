// The seed paper's grid: per-cell linked lists, built in one pass with
// atomicExchange on the cell heads (the 2007 paper needed one render pass
// per sphere in the fullest cell). Mirrors engine/cpu/grid.rs; the order
// within a list depends on thread timing, the set does not.

@group(0) @binding(0) var<storage, read> params: Params;
@group(0) @binding(1) var<storage, read> cell_status: array<vec4<i32>>;
@group(0) @binding(2) var<storage, read_write> heads: array<atomic<u32>>;
@group(0) @binding(3) var<storage, read_write> next: array<u32>;
// The Verlet list's rebuild flag (neighbours.wgsl): with a list
// (params.sizes.w > 0) the grid is rebuilt only when the list is.
@group(0) @binding(4) var<storage, read> neighbour_flag: array<u32, 4>;

fn skip_build() -> bool {
    return params.sizes.w != 0u && neighbour_flag[0] == 0u;
}

@compute @workgroup_size(64)
fn clear_heads(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let c = thread_index(gid, groups);
    if (c < params.grid_dims.w && !skip_build()) {
        atomicStore(&heads[c], NO_PARTNER);
    }
}

@compute @workgroup_size(64)
fn insert(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let i = thread_index(gid, groups);
    if (i >= params.sizes.x || cell_status[i].w != ACTIVE || skip_build()) {
        return;
    }
    next[i] = atomicExchange(&heads[grid_cell(params, cell_status[i].xyz)], i);
}

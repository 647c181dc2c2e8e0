// The history half of reorder.wgsl: slot k receives the contact slots of the
// sphere in order[k], its partners renamed by `rank` (the slot each partner
// moved to), then copy_back makes the permuted table current.

@group(0) @binding(0) var<storage, read> params: Params;
@group(0) @binding(1) var<storage, read> order: array<u32>;
@group(0) @binding(2) var<storage, read> rank: array<u32>;
@group(0) @binding(3) var<storage, read_write> partners: array<u32>;
@group(0) @binding(4) var<storage, read_write> shear: array<vec4<f32>>;
@group(0) @binding(5) var<storage, read_write> partners_sorted: array<u32>;
@group(0) @binding(6) var<storage, read_write> shear_sorted: array<vec4<f32>>;

@compute @workgroup_size(64)
fn permute_history(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let k = thread_index(gid, groups);
    if (k >= params.sizes.x) {
        return;
    }
    let old = order[k];
    let slots = params.sizes.y;
    let stride = slots + params.sizes.z;
    for (var s = 0u; s < slots; s++) {
        let p = partners[old * slots + s];
        if (p == NO_PARTNER) {
            partners_sorted[k * slots + s] = NO_PARTNER;
            break;
        }
        partners_sorted[k * slots + s] = rank[p];
        shear_sorted[k * stride + s] = shear[old * stride + s];
    }
    for (var w = slots; w < stride; w++) {
        shear_sorted[k * stride + w] = shear[old * stride + w];
    }
}

@compute @workgroup_size(64)
fn copy_back_history(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    let k = thread_index(gid, groups);
    if (k >= params.sizes.x) {
        return;
    }
    let slots = params.sizes.y;
    let stride = slots + params.sizes.z;
    for (var s = 0u; s < slots; s++) {
        let p = partners_sorted[k * slots + s];
        partners[k * slots + s] = p;
        if (p == NO_PARTNER) {
            break;
        }
        shear[k * stride + s] = shear_sorted[k * stride + s];
    }
    for (var w = slots; w < stride; w++) {
        shear[k * stride + w] = shear_sorted[k * stride + w];
    }
}

// neighbours.wgsl's state accessors without state texels (buffers.rs
// StateTexels: GPUs): the state is read from its buffers.

fn pos_r_of(j: u32) -> vec4<f32> {
    return pos_r[j];
}

fn cell_status_of(j: u32) -> vec4<i32> {
    return cell_status[j];
}

fn set_built_at(i: u32, x: vec4<f32>) {
    built_at[i] = x;
}

// reorder.wgsl without state texels (buffers.rs StateTexels: GPUs).

fn set_texels(k: u32, offset_r: vec4<f32>, v: vec4<f32>, w: vec4<f32>, status: vec4<i32>) {
}

// reorder.wgsl's copy into the state texels (buffers.rs StateTexels, on
// CPU adapters).
@group(0) @binding(15) var pos_r_texels: texture_storage_2d<rgba32float, write>;
@group(0) @binding(16) var cell_status_texels: texture_storage_2d<rgba32sint, write>;
@group(0) @binding(17) var vel_im_texels: texture_storage_2d<rgba32float, write>;
@group(0) @binding(18) var omega_ii_texels: texture_storage_2d<rgba32float, write>;

fn set_texels(k: u32, offset_r: vec4<f32>, v: vec4<f32>, w: vec4<f32>, status: vec4<i32>) {
    textureStore(pos_r_texels, state_texel(k), offset_r);
    textureStore(cell_status_texels, state_texel(k), status);
    textureStore(vel_im_texels, state_texel(k), v);
    textureStore(omega_ii_texels, state_texel(k), w);
}

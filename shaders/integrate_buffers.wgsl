// integrate.wgsl's state accessors without state texels (buffers.rs
// StateTexels: GPUs): the state is read from its buffers and written there;
// the family binds no textures.

fn pos_r_of(i: u32) -> vec4<f32> {
    return pos_r[i];
}

fn cell_status_of(i: u32) -> vec4<i32> {
    return cell_status[i];
}

fn vel_im_of(i: u32) -> vec4<f32> {
    return vel_im[i];
}

fn omega_ii_of(i: u32) -> vec4<f32> {
    return omega_ii[i];
}

fn force_e_of(i: u32) -> vec4<f32> {
    return force_e[i];
}

fn torque_o_of(i: u32) -> vec4<f32> {
    return torque_o[i];
}

fn built_at_of(i: u32) -> vec4<f32> {
    return built_at[i];
}

fn set_offset_r(i: u32, offset_r: vec4<f32>) {
    pos_r[i] = offset_r;
}

fn set_cell_status(i: u32, status: vec4<i32>) {
    cell_status[i] = status;
}

fn set_velocities(i: u32, v: vec4<f32>, w: vec4<f32>) {
    vel_im[i] = v;
    omega_ii[i] = w;
}

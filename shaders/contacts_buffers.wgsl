// contacts.wgsl's state accessors without state texels (buffers.rs
// StateTexels: GPUs): the state is read from its buffers.

fn pos_r_of(j: u32) -> vec4<f32> {
    return pos_r[j];
}

fn cell_status_of(j: u32) -> vec4<i32> {
    return cell_status[j];
}

fn vel_im_of(j: u32) -> vec4<f32> {
    return vel_im[j];
}

fn omega_ii_of(j: u32) -> vec4<f32> {
    return omega_ii[j];
}

fn set_loads(i: u32, force: vec4<f32>, torque: vec4<f32>) {
    force_e[i] = force;
    torque_o[i] = torque;
}

// Velocity Verlet in LIGGGHTS' split, mirroring CpuEngine::dem_step and
// physics/integrator.rs: `kick_and_drift` applies the last step's second
// half kick (when SECOND_HALF_PENDING), this step's first, drifts (and
// re-homes the offset, see common.wgsl), removes escaped spheres and, with
// a Verlet list, notes whether the sphere moved past half the skin (as
// CpuEngine::kick_and_drift: one pass instead of three) and plans this
// step's rebuild (see `plan_rebuild`). Both half kicks use the same forces,
// the last step's, one after the other: the arithmetic of a separate kick
// pass. `second_half` is that kick alone, for whatever reads the velocities
// between steps (GpuEngine::settle).

// Its globals are declared by its binding table (src/engine/gpu/integrate.rs):
// names, types and access modes there.

// A private copy, set first thing by each entry point: see common.wgsl.
var<private> params: Params;
// The state accessors (pos_r_of, ..., set_offset_r, set_cell_status,
// set_velocities) come
// from integrate_texels.wgsl or integrate_buffers.wgsl,
// appended by the host: a device that keeps no state texels (buffers.rs
// StateTexels) may not allow the read-write storage textures the first
// declares.

// With a Verlet list (a pipeline constant): plan the rebuild.
override PLAN_REBUILD: bool = false;
// neighbour_flag[0]: bit 31 some sphere moved past half the skin, the rest
// the workgroups of this dispatch done (see plan_rebuild).
const REBUILD_BIT: u32 = 0x80000000u;
var<workgroup> outgrown_here: atomic<u32>;

// A velocity (xyz, and its inverse mass or inertia in w) after a half
// kick by a force or torque.
fn kicked(v: vec4<f32>, load: vec4<f32>) -> vec4<f32> {
    let half_dt = 0.5 * params.dt_s;
    return vec4<f32>(v.xyz + (half_dt * v.w) * load.xyz, v.w);
}

// Whether the last step's second half kick is still to be applied: a
// pipeline constant (GpuEngine records the variant that matches).
override SECOND_HALF_PENDING: bool = true;

// With state texels (integrate_texels.wgsl), whether the positions and
// velocities go to their buffers too: only the sorted grid reads those
// between steps (its reorder); otherwise GpuEngine::settle fills them from
// the texels before anything reads them. (Lavapipe stores to a buffer a
// word and a lane at a time.)
override MOTION_BUFFERS: bool = true;

@compute @workgroup_size(64)
fn kick_and_drift(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>,
                  @builtin(local_invocation_index) lane: u32) {
    params = params_buffer;
    if (PLAN_REBUILD) {
        // Set here rather than left to wgpu's zeroing of workgroup memory,
        // which a backend may be asked to skip.
        if (lane == 0u) {
            atomicStore(&outgrown_here, 0u);
        }
        workgroupBarrier();
    }
    let i = thread_index(gid, groups);
    if (i < params.n_spheres && status_of(cell_status_of(i).w) == ACTIVE && advance(i)) {
        atomicStore(&outgrown_here, 1u);
    }
    if (PLAN_REBUILD) {
        plan_rebuild(lane, groups.x * groups.y);
    }
}

// Kicks and drifts sphere i; returns whether it moved past half the skin
// since the list's build.
fn advance(i: u32) -> bool {
    // The state is loaded once and stored once, the kicks in registers: as
    // far as the shader compiler knows a store to one buffer may alias
    // another, so a load after a store is a load again (docs/cost-model.md,
    // "Measurements behind code choices").
    let status = cell_status_of(i);
    var v = vel_im_of(i);
    var w = omega_ii_of(i);
    let force = force_e_of(i);
    let torque = torque_o_of(i);
    if (SECOND_HALF_PENDING) {
        v = kicked(v, force);
        w = kicked(w, torque);
    }
    v = kicked(v, force);
    w = kicked(w, torque);
    let p = pos_r_of(i);
    let homed = rehome(params, status.xyz, p.xyz + params.dt_s * v.xyz);
    let removed = escape_status(params, absolute_position(params, homed.cell, homed.offset));
    set_offset_r(i, vec4<f32>(homed.offset, p.w));
    // The cell and status only where they changed (a sphere crossed into
    // another cell or left), a few spheres a step: lavapipe stores a word
    // and a lane at a time, for the lanes whose condition holds only.
    let status_now = vec4<i32>(homed.cell, with_status(status.w, removed));
    if (any(status_now != status)) {
        set_cell_status(i, status_now);
    }
    var outgrown = false;
    if (removed != ACTIVE) {
        v = vec4<f32>(0.0, 0.0, 0.0, v.w);
        w = vec4<f32>(0.0, 0.0, 0.0, w.w);
    } else if (PLAN_REBUILD) {
        let moved = from_domain_min(params, homed.cell, homed.offset) - built_at_of(i).xyz;
        let half_skin = 0.5 * params.skin_m;
        outgrown = dot(moved, moved) > half_skin * half_skin;
    }
    set_velocities(i, v, w);
    return outgrown;
}

// Once every workgroup has drifted its spheres, the last one to finish
// writes this step's rebuild dispatch arguments: the rebuild kernels' full
// sizes, or no workgroups at all (a kernel of its own cost lavapipe a
// dispatch a step). Each workgroup sets the flag's bit, if one of its
// spheres outgrew the list, and then counts itself done, both on the one
// atomic word: updates of one location are seen in one order by all, so
// the workgroup whose count completes the dispatch sees every other's bit
// (with two words, WGSL's relaxed atomics would promise no such thing).
fn plan_rebuild(lane: u32, workgroups: u32) {
    workgroupBarrier();
    if (lane != 0u) {
        return;
    }
    if (atomicLoad(&outgrown_here) != 0u) {
        atomicOr(&neighbour_flag[0], REBUILD_BIT);
    }
    let before = atomicAdd(&neighbour_flag[0], 1u);
    if ((before & ~REBUILD_BIT) + 1u != workgroups) {
        return;
    }
    let rebuild = (before & REBUILD_BIT) != 0u;
    let half = arrayLength(&rebuild_dispatch) / 2u;
    for (var k = 0u; k < half; k++) {
        // An x count of 0 dispatches nothing.
        let skip = !rebuild && k % 3u == 0u;
        rebuild_dispatch[k] = select(rebuild_dispatch[half + k], 0u, skip);
    }
    atomicStore(&neighbour_flag[0], 0u);
    if (rebuild) {
        atomicAdd(&neighbour_flag[3], 1u);
    }
}

@compute @workgroup_size(64)
fn second_half(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    params = params_buffer;
    let i = thread_index(gid, groups);
    if (i >= params.n_spheres || status_of(cell_status_of(i).w) != ACTIVE) {
        return;
    }
    set_velocities(i, kicked(vel_im_of(i), force_e_of(i)), kicked(omega_ii_of(i), torque_o_of(i)));
}

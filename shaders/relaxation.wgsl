// The seed paper's collision response, mirroring CpuEngine::relaxation_step:
// position Verlet (`predict`), then Jacobi iterations of `corrections` (each
// sphere's inverse-mass share of all its overlaps, from the same positions)
// and `apply` (scaled by the relaxation factor), then `finish` (implicit
// velocities) and `tally` (contact counts and overlaps, no forces).

// Its globals are declared by its binding table (src/engine/gpu/relaxation.rs):
// names, types and access modes there.

// A private copy, set first thing by each entry point: see common.wgsl.
var<private> params: Params;

override GRID_SORTED: bool = false;

// Moves sphere i to `offset` and re-homes it (its previous offset moves
// along); with `remove`, removes it if it escaped (CpuEngine::remove_escaped).
fn settle(i: u32, offset: vec3<f32>, remove: bool) {
    let homed = rehome(params, cell_status[i].xyz, offset);
    pos_r[i] = vec4<f32>(homed.offset, pos_r[i].w);
    previous[i] = vec4<f32>(previous[i].xyz - homed.shift, 0.0);
    var removed = ACTIVE;
    if (remove) {
        removed = escape_status(params, absolute_position(params, homed.cell, homed.offset));
    }
    cell_status[i] = vec4<i32>(homed.cell, with_status(cell_status[i].w, removed));
    if (removed != ACTIVE) {
        vel_im[i] = vec4<f32>(0.0, 0.0, 0.0, vel_im[i].w);
        omega_ii[i] = vec4<f32>(0.0, 0.0, 0.0, omega_ii[i].w);
    }
}

@compute @workgroup_size(64)
fn predict(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    params = params_buffer;
    let i = thread_index(gid, groups);
    if (i >= params.n_spheres || status_of(cell_status[i].w) != ACTIVE) {
        return;
    }
    let dt = params.dt_s;
    let x = pos_r[i].xyz;
    let prev = previous[i].xyz;
    previous[i] = vec4<f32>(x, 0.0);
    settle(i, 2.0 * x - prev + params.gravity_m_s2 * (dt * dt), true);
}

struct Overlaps {
    displacement: vec3<f32>,
    overlap_max: f32,
    n_contacts: u32,
}

fn visit(i: u32, j: u32, acc: ptr<function, Overlaps>) {
    if (j == i) {
        return;
    }
    let a = pos_r[i];
    let b = pos_r[j];
    let delta = separation(params, cell_status[i].xyz, a.xyz, cell_status[j].xyz, b.xyz);
    let radius_sum = a.w + b.w;
    let distance_sq = dot(delta, delta);
    if (distance_sq >= radius_sum * radius_sum) {
        return;
    }
    let distance = sqrt(distance_sq);
    let overlap = radius_sum - distance;
    let wi = vel_im[i].w;
    let wj = vel_im[j].w;
    (*acc).displacement += (delta / distance) * (overlap * wi / (wi + wj));
    (*acc).overlap_max = max((*acc).overlap_max, overlap / (a.w * b.w / radius_sum));
    (*acc).n_contacts += 1u;
}

fn visit_cell(i: u32, cell: u32, acc: ptr<function, Overlaps>) {
    if (GRID_SORTED) {
        for (var k = grid_a[cell]; k < grid_a[cell + 1u]; k++) {
            visit(i, k, acc);
        }
    } else {
        var j = grid_a[cell];
        while (j != NO_PARTNER) {
            visit(i, j, acc);
            j = grid_b[j];
        }
    }
}

// Overlap displacements of sphere i from its neighbours and the walls.
fn overlaps(i: u32) {
    let home = cell_status[i].xyz;
    let r = pos_r[i].w;
    var acc = Overlaps(vec3<f32>(0.0), 0.0, 0u);
    let c = clamp(home, vec3<i32>(0), vec3<i32>(params.grid_dims) - vec3<i32>(1));
    let lo = max(c - vec3<i32>(1), vec3<i32>(0));
    let hi = min(c + vec3<i32>(1), vec3<i32>(params.grid_dims) - vec3<i32>(1));
    for (var z = lo.z; z <= hi.z; z++) {
        for (var y = lo.y; y <= hi.y; y++) {
            for (var xc = lo.x; xc <= hi.x; xc++) {
                visit_cell(i, cell_index(params, vec3<u32>(vec3<i32>(xc, y, z))), &acc);
            }
        }
    }
    var n_wall = 0u;
    for (var w = 0u; w < N_WALLS; w++) {
        let wall = walls[w];
        if (wall.enabled == 0u) {
            continue;
        }
        let prox = wall_proximity(wall, from_anchor(params, wall, home, pos_r[i].xyz), r);
        if (prox.w < r) {
            acc.displacement += prox.xyz * (r - prox.w);
            acc.overlap_max = max(acc.overlap_max, (r - prox.w) / r);
            n_wall += 1u;
        }
    }
    correction[i] = vec4<f32>(acc.displacement, 0.0);
    torque_o[i] = vec4<f32>(0.0, 0.0, 0.0, acc.overlap_max);
    counts[i] = vec2<u32>(acc.n_contacts, n_wall);
}

@compute @workgroup_size(64)
fn corrections(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    params = params_buffer;
    let i = thread_index(gid, groups);
    if (i >= params.n_spheres) {
        return;
    }
    correction[i] = vec4<f32>(0.0);
    torque_o[i] = vec4<f32>(0.0);
    counts[i] = vec2<u32>(0u);
    if (status_of(cell_status[i].w) == ACTIVE) {
        overlaps(i);
    }
}

@compute @workgroup_size(64)
fn apply(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    params = params_buffer;
    let i = thread_index(gid, groups);
    if (i >= params.n_spheres || status_of(cell_status[i].w) != ACTIVE) {
        return;
    }
    settle(i, pos_r[i].xyz + params.relaxation_factor * correction[i].xyz, false);
}

@compute @workgroup_size(64)
fn finish(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    params = params_buffer;
    let i = thread_index(gid, groups);
    if (i >= params.n_spheres || status_of(cell_status[i].w) != ACTIVE) {
        return;
    }
    let v = (pos_r[i].xyz - previous[i].xyz) / params.dt_s;
    vel_im[i] = vec4<f32>(v, vel_im[i].w);
    settle(i, pos_r[i].xyz, true);
}

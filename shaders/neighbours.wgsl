// Verlet neighbour list with a skin, mirroring engine/cpu/neighbours.rs: a
// sphere lists the spheres whose surfaces were within `skin` of its own at
// the last build; the list (and the linked-list grid it is built from) is
// rebuilt only when some sphere has moved more than half the skin since.
// The decision stays on the device — no read-back per step: the drift
// (integrate.wgsl kick_and_drift) tests every sphere and writes the
// indirect dispatch arguments of the grid kernels and build_list (their
// full sizes, or no workgroups at all: a dispatch over every sphere
// that returns at once still costs a pass over every sphere).
//
// flag: [0] the drift's (integrate.wgsl), [1] most partners a sphere needed
// beyond its list slots, [2] that sphere, [3] builds so far.
//
// A build also notes, per sphere, the walls within its radius plus the skin
// of its build position (as the CPU's NeighbourList): only those can touch it
// before the next build, and compute_loads tests no other (most spheres of
// a pour are far from every wall).

// Its globals are declared by its binding table (src/engine/gpu/neighbours.rs):
// names, types and access modes there.

// A private copy, set first thing by each entry point: see common.wgsl.
var<private> params: Params;
// The state accessors (pos_r_of, cell_status_of, set_built_at) come from
// neighbours_texels.wgsl or neighbours_buffers.wgsl, appended by the host.
// `list` holds the rows of a build_list pipeline's row chunk only
// (CHUNK_FIRST, CHUNK_COUNT: common.wgsl); the other kernels here do not
// touch it.

// Bit w: wall w (enabled or not: events switch walls) within reach of a
// sphere of radius r built at `built` (from the domain's minimum corner).
// Distance to a wall changes no faster than the sphere moves, and it moves
// less than half the skin before the next build.
fn near_wall_bits(built: vec3<f32>, r: f32) -> vec2<u32> {
    var bits = vec2<u32>(0u);
    let reach = r + params.skin_m;
    for (var w = 0u; w < N_WALLS; w++) {
        // From the domain's corner, not by cells: within the skin's margin.
        let wall = walls[w];
        let anchor = from_domain_min(params, wall.anchor_cell, wall.anchor_offset_m);
        if (wall_proximity(wall, built - anchor, reach).w < reach) {
            bits[w / 32u] |= 1u << (w % 32u);
        }
    }
    return bits;
}

@compute @workgroup_size(64)
fn note_near_walls(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    params = params_buffer;
    let i = thread_index(gid, groups);
    if (i < params.n_spheres) {
        near_walls[i] = near_wall_bits(built_at[i].xyz, pos_r_of(i).w);
    }
}

// Lists j for sphere i (offset and radius a, home cell cell_i; its row of
// the list starts at `row`) if their surfaces are within the skin. Sphere
// i's values come as arguments, loaded once: as far as the shader compiler
// knows the list's stores may alias the buffers they came from (as in
// contacts.wgsl).
fn consider(i: u32, a: vec4<f32>, cell_i: vec3<i32>, row: u32, j: u32, n: ptr<function, u32>) {
    if (j == i) {
        return;
    }
    let b = pos_r_of(j);
    let delta = separation(params, cell_i, a.xyz, cell_status_of(j).xyz, b.xyz);
    let reach = a.w + b.w + params.skin_m;
    if (dot(delta, delta) < reach * reach) {
        if (*n < params.verlet_slots) {
            list[row + *n] = j;
        }
        *n += 1u;
    }
}

@compute @workgroup_size(64)
fn build_list(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    params = params_buffer;
    let local = thread_index(gid, groups);
    if (local >= CHUNK_COUNT) {
        return;
    }
    let i = CHUNK_FIRST + local;
    var n = 0u;
    let home = cell_status[i];
    let offset_r = pos_r_of(i);
    let row = row_of(i) * params.verlet_slots;
    if (status_of(home.w) == ACTIVE) {
        let c = clamp(home.xyz, vec3<i32>(0), vec3<i32>(params.grid_dims) - vec3<i32>(1));
        let lo = max(c - vec3<i32>(1), vec3<i32>(0));
        let hi = min(c + vec3<i32>(1), vec3<i32>(params.grid_dims) - vec3<i32>(1));
        for (var z = lo.z; z <= hi.z; z++) {
            for (var y = lo.y; y <= hi.y; y++) {
                for (var x = lo.x; x <= hi.x; x++) {
                    var j = heads[cell_index(params, vec3<u32>(vec3<i32>(x, y, z)))];
                    while (j != NO_PARTNER) {
                        consider(i, offset_r, home.xyz, row, j, &n);
                        j = next[j];
                    }
                }
            }
        }
    }
    if (n > params.verlet_slots) {
        atomicMax(&flag[1], n);
        atomicStore(&flag[2], i);
    }
    list_count[i] = min(n, params.verlet_slots);
    // The build position and radius as this thread has them: read back
    // from their buffers they were a load after a store, and a second
    // fetch of the sphere's texel.
    let built = from_domain_min(params, home.xyz, offset_r.xyz);
    set_built_at(i, vec4<f32>(built, 0.0));
    near_walls[i] = near_wall_bits(built, offset_r.w);
}

// Forces, torques and contact tallies of every sphere, one thread per sphere,
// mirroring sphere_load in engine/cpu/forces.rs: each sphere sums its own
// contacts (each pair is evaluated from both sides), so no two threads
// write the same memory. Tangential history lives in fixed slots per sphere:
// `slots` sphere-sphere slots (partner id + shear) then one shear slot per
// wall, one table advanced in place: each thread rewrites only its own row,
// the contacts that last moved to the front in their order (no write passes
// a read), then the new ones appended in list order. The CPU's sphere_load
// keeps list order through a scratch row, which a GPU thread does not have
// for `slots` slots: the same contacts and springs, summed in another order.

// Its globals are declared by its binding table (src/engine/gpu/contacts.rs):
// names, types and access modes there.

// A private copy, set first thing by each entry point: see common.wgsl.
var<private> params: Params;
// The history and the Verlet list hold the rows of this pipeline's
// row chunk only (CHUNK_FIRST, CHUNK_COUNT: common.wgsl).
// The state accessors (pos_r_of, cell_status_of, vel_im_of, omega_ii_of,
// set_loads) come from contacts_texels.wgsl or contacts_buffers.wgsl,
// appended by the host.

// The first slot of sphere i's history row.
fn history_row(i: u32) -> u32 {
    return row_of(i) * (params.slots + params.n_walls);
}

// The spring a history slot holds.
fn spring_of(entry: vec4<u32>) -> vec3<f32> {
    return bitcast<vec3<f32>>(entry.xyz);
}

fn set_slot(slot: u32, spring: vec3<f32>, partner: u32) {
    history[slot] = vec4<u32>(bitcast<vec3<u32>>(spring), partner);
}

override GRID_SORTED: bool = false;
// Whether the engine keeps a Verlet list (params.verlet_slots > 0), fixed when
// the pipeline is made: lavapipe runs the body of every `if` whatever its
// condition (its compute code is predicated, lanes masked off), and a loop
// at least once, so a branch on a buffer value cost the force pass the
// grid search as well as the list's.
override VERLET_LIST: bool = false;
// The contact law (params.law), fixed when the pipeline is made: a
// branch on a value read from a buffer runs both laws on lavapipe, so
// Hertz-Mindlin would pay for Hooke's pow() and the reverse.
override CONTACT_LAW: u32 = LAW_HERTZ_MINDLIN;

struct Accumulator {
    force: vec3<f32>,
    torque: vec3<f32>,
    energy: f32,
    overlap_max: f32,
}

// The thread's own sphere, loaded once: the partner loops below store to
// the history between their loads, and as far as the shader compiler knows
// a store to one buffer may alias another, so each test loaded sphere i
// again. Its velocities are loaded once too (below); the gain is in
// docs/cost-model.md, "Measurements behind code choices".
struct Me {
    i: u32,
    // Offset from the home cell's centre, and radius (pos_r[i]).
    offset_r: vec4<f32>,
    cell: vec3<i32>,
    // Sphere i's first history slot.
    row: u32,
    // Sphere i's particle material (cell_status.w).
    material: u32,
}

// Pass 1 of a sphere: are i and j in contact? Only the cheap distance test
// runs in the divergent neighbour loops; the contact law runs once per
// contact found (pass 2), which keeps SIMD lanes busy on GPUs and lavapipe.
fn touches(me: Me, j: u32) -> bool {
    if (j == me.i) {
        return false;
    }
    let b = pos_r_of(j);
    let delta = separation(params, me.cell, me.offset_r.xyz, cell_status_of(j).xyz, b.xyz);
    let radius_sum = me.offset_r.w + b.w;
    return dot(delta, delta) < radius_sum * radius_sum;
}

// Pass 2 gathers what the contact law needs for one contact, sphere or
// wall, and calls it from one place: on SIMD hardware (GPUs, lavapipe) a
// call site runs for every lane whenever any lane needs it, so one loop over
// all of a sphere's contacts runs the law max(contacts) times per lane,
// where a loop over partners and then one per wall ran it once per wall any
// lane touched (measured on lavapipe: walls were half of a pour's step).
struct Pending {
    c: Kinematics,
    pair: Pair,
    shear_old: vec3<f32>,
    // Where the advanced spring goes, and the slot's partner (0 for a wall).
    slot: u32,
    partner: u32,
    // A sphere pair's energy is shared by both spheres, a wall's is not.
    energy_share: f32,
}

// v_i, w_i: sphere i's vel_im and omega_ii; entry: history slot k (the
// partner j and its spring), read once by the caller.
fn sphere_contact(me: Me, v_i: vec4<f32>, w_i: vec4<f32>, entry: vec4<u32>, k: u32) -> Pending {
    let j = entry.w;
    let a = me.offset_r;
    let b = pos_r_of(j);
    let home_j = cell_status_of(j);
    let delta = separation(params, me.cell, a.xyz, home_j.xyz, b.xyz);
    let radius_sum = a.w + b.w;
    let distance = sqrt(dot(delta, delta));
    let overlap = radius_sum - distance;
    let lever_i = a.w - 0.5 * overlap;
    let lever_j = b.w - 0.5 * overlap;
    let rolling = lever_i * w_i.xyz + lever_j * omega_ii_of(j).xyz;
    let v_j = vel_im_of(j);
    let mi = 1.0 / v_i.w;
    let mj = 1.0 / v_j.w;
    let c = kinematics(delta / distance, overlap, v_i.xyz - v_j.xyz, rolling, lever_i,
                       a.w * b.w / radius_sum, mi * mj / (mi + mj));
    let pair = pairs[me.material * params.n_materials + material_of(home_j.w)];
    return Pending(c, pair, spring_of(entry), me.row + k, j, 0.5);
}

fn wall_contact(me: Me, v_i: vec4<f32>, w_i: vec4<f32>, w: u32) -> Pending {
    let r_i = me.offset_r.w;
    let wall = walls[w];
    let prox = wall_proximity(wall, from_anchor(params, wall, me.cell, me.offset_r.xyz), r_i);
    let c = sphere_wall(v_i.xyz, w_i.xyz, r_i, 1.0 / v_i.w, prox.xyz, prox.w);
    let slot = me.row + params.slots + w;
    let n = params.n_materials;
    return Pending(c, pairs[n * n + w * n + me.material], spring_of(history[slot]), slot, 0u, 1.0);
}

// Appends partner j of sphere i with a fresh spring, unless it is one of
// the `lasting` contacts at the front of the row.
fn record_contact(me: Me, j: u32, lasting: u32, n: ptr<function, u32>) {
    if (!touches(me, j)) {
        return;
    }
    for (var k = 0u; k < lasting; k++) {
        if (history[me.row + k].w == j) {
            return;
        }
    }
    if (*n < params.slots) {
        set_slot(me.row + *n, vec3<f32>(0.0), j);
    }
    *n += 1u;
}

fn visit_cell(me: Me, cell: u32, lasting: u32, n: ptr<function, u32>) {
    if (GRID_SORTED) {
        for (var k = grid_a[cell]; k < grid_a[cell + 1u]; k++) {
            record_contact(me, k, lasting, n);
        }
    } else {
        var j = grid_a[cell];
        while (j != NO_PARTNER) {
            record_contact(me, j, lasting, n);
            j = grid_b[j];
        }
    }
}

@compute @workgroup_size(64)
fn compute_loads(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    params = params_buffer;
    let local = thread_index(gid, groups);
    if (local >= CHUNK_COUNT) {
        return;
    }
    let i = CHUNK_FIRST + local;
    let slots = params.slots;
    let home = cell_status_of(i);
    // A sphere that left (discharged, lost) takes the same path with
    // nothing to visit: no last contacts, partners or walls, no gravity.
    // Its loads and counts come out 0 and its row ends at slot 0. (An
    // early return would cost lavapipe its stores at every step: it runs
    // every `if` body, see VERLET_LIST.)
    let in_play = status_of(home.w) == ACTIVE;
    let me = Me(i, pos_r_of(i), home.xyz, history_row(i), material_of(home.w));
    let r_i = me.offset_r.w;
    let gravity_n = select(vec3<f32>(0.0), params.gravity_m_s2 / vel_im_of(i).w, in_play);
    var acc = Accumulator(gravity_n, vec3<f32>(0.0), 0.0, 0.0);
    // The last step's contact counts (sphere, wall): the row holds that
    // many sphere contacts (capped at the slots), then NO_PARTNER. Most
    // spheres of a pour have none, and their row is then not read at all.
    // The last step's counts as stored (buffers.rs COUNTS_UNEVALUATED before
    // the first pass).
    let stored = counts[i];
    let before = select(vec2<u32>(0u), stored, in_play);
    // The last step's contacts that still overlap, moved to the front in
    // their order (slot `lasting` <= slot k: a write never passes a read).
    var lasting = 0u;
    for (var k = 0u; k < min(before.x, slots); k++) {
        let entry = history[me.row + k];
        let j = entry.w;
        if (j == NO_PARTNER) {
            break;
        }
        if (status_of(cell_status_of(j).w) == ACTIVE && touches(me, j)) {
            if (lasting != k) {
                history[me.row + lasting] = entry;
            }
            lasting += 1u;
        }
    }
    // Then the listed partners that touch and are not among them.
    var n_contacts = lasting;
    let c = clamp(home.xyz, vec3<i32>(0), vec3<i32>(params.grid_dims) - vec3<i32>(1));
    let lo = max(c - vec3<i32>(1), vec3<i32>(0));
    let hi = select(lo - vec3<i32>(1),
                    min(c + vec3<i32>(1), vec3<i32>(params.grid_dims) - vec3<i32>(1)), in_play);
    if (VERLET_LIST) {
        // Listed partners, in build order; some may have left since.
        let base = local * params.verlet_slots;
        // The count loaded once: a loop bound is evaluated at every
        // iteration, and after the history stores a load again.
        let listed = select(0u, neighbour_count[i], in_play);
        for (var k = 0u; k < listed; k++) {
            let j = neighbour_list[base + k];
            if (status_of(cell_status_of(j).w) == ACTIVE) {
                record_contact(me, j, lasting, &n_contacts);
            }
        }
    } else {
        for (var z = lo.z; z <= hi.z; z++) {
            for (var y = lo.y; y <= hi.y; y++) {
                for (var xc = lo.x; xc <= hi.x; xc++) {
                    visit_cell(me, cell_index(params, vec3<u32>(vec3<i32>(xc, y, z))), lasting, &n_contacts);
                }
            }
        }
    }
    if (n_contacts > slots) {
        atomicMax(&overflow[0], n_contacts);
        atomicStore(&overflow[1], i);
    }
    // The row's end, unless it is where it was: the last step wrote its
    // end at slot stored.x, and this step wrote only slots before
    // n_contacts. (Lavapipe stores a word and a lane at a time, for the
    // lanes whose condition holds only; a leaver's first step out ends its
    // row at slot 0, and its count, stored as 0, keeps it there.)
    if (n_contacts < slots && n_contacts != stored.x) {
        history[me.row + n_contacts].w = NO_PARTNER;
    }
    // Walls touched, as bits (at most 64 walls: scenario::MAX_WALL_SURFACES);
    // the springs of the others are cleared. A wall slot holds a spring only
    // while its wall is touched, so a sphere that touched no wall at the
    // last step (before.y = 0: most spheres) has none to clear: a store
    // per wall and sphere saved. (The sorted grid's reorder moves the counts
    // with the spheres.)
    let clear = before.y != 0u;
    var wall_bits = vec2<u32>(0u);
    var n_wall_contacts = 0u;
    var near = select(vec2<u32>(0u), vec2<u32>(0xffffffffu), in_play);
    if (VERLET_LIST) {
        // The second word only where there are more than 32 walls (a
        // load a word and a lane at a time on lavapipe: this vec2 was a
        // tenth of the force pass's time there).
        var listed_walls = vec2<u32>(near_walls[i].x, 0u);
        if (N_WALLS > 32u) {
            listed_walls.y = near_walls[i].y;
        }
        near = select(vec2<u32>(0u), listed_walls, in_play);
    }
    for (var w = 0u; w < N_WALLS; w++) {
        var touching = false;
        if ((near[w / 32u] & (1u << (w % 32u))) != 0u) {
            let wall = walls[w];
            let rel = from_anchor(params, wall, me.cell, me.offset_r.xyz);
            touching = wall.enabled != 0u && wall_proximity(wall, rel, r_i).w < r_i;
        }
        if (touching) {
            wall_bits[w / 32u] |= 1u << (w % 32u);
            n_wall_contacts += 1u;
        } else if (clear) {
            set_slot(me.row + slots + w, vec3<f32>(0.0), 0u);
        }
    }
    // Sphere contacts first, then walls in order: the CPU's order of sums.
    let n_sphere = min(n_contacts, slots);
    // Sphere i's velocities, loaded once, and only where there is a contact
    // (most spheres of a pour have none).
    var v_i = vec4<f32>(0.0);
    var w_i = vec4<f32>(0.0);
    if (n_sphere + n_wall_contacts > 0u) {
        v_i = vel_im_of(i);
        w_i = omega_ii_of(i);
    }
    for (var k = 0u; k < n_sphere + n_wall_contacts; k++) {
        var p: Pending;
        if (k < n_sphere) {
            p = sphere_contact(me, v_i, w_i, history[me.row + k], k);
        } else {
            let word = select(1u, 0u, wall_bits.x != 0u);
            let w = 32u * word + countTrailingZeros(wall_bits[word]);
            wall_bits[word] &= wall_bits[word] - 1u;
            p = wall_contact(me, v_i, w_i, w);
        }
        let r = respond(CONTACT_LAW, p.pair, p.c, p.shear_old, params.dt_s,
                        params.update_history != 0u, params.characteristic_velocity_m_s);
        acc.force += r.force;
        acc.torque += r.torque;
        acc.energy += p.energy_share * r.elastic_energy;
        acc.overlap_max = max(acc.overlap_max, p.c.overlap / p.c.effective_radius);
        set_slot(p.slot, r.shear, p.partner);
    }
    let counted = vec2<u32>(n_contacts, n_wall_contacts);
    // A sphere in play that touched nothing at the last step and touches
    // nothing now has the loads it was last given: its weight (gravity and
    // mass are fixed for a run), no torque, energy or overlap. Those stay
    // (most spheres of a pour: lavapipe stores a word and a lane at a
    // time, for the lanes whose condition holds only). The counts start as
    // buffers.rs COUNTS_UNEVALUATED, so the first pass gives every sphere
    // its loads; on the sorted grid a slot's loads are its last occupant's.
    let unchanged = !GRID_SORTED && in_play && all(stored == vec2<u32>(0u))
        && all(counted == vec2<u32>(0u));
    if (!unchanged) {
        set_loads(i, vec4<f32>(acc.force, acc.energy), vec4<f32>(acc.torque, acc.overlap_max));
    }
    if (any(counted != stored)) {
        counts[i] = counted;
    }
}

// Parameters are read from storage buffers, not uniforms: see Binding in
// src/engine/gpu/bindings.rs for the reason. Each kernel family's binding
// table declares them as `params_buffer` and each entry point first copies
// them into the private `params` that everything reads: as far as the
// shader compiler knows a store to any buffer may change them, so every
// use after a store loaded them again (a function given `params` loads all
// 32 words), and on lavapipe buffer loads are dear (the gain:
// docs/cost-model.md, "Measurements behind code choices").
//
// Shared by every kernel (prepended to each kernel file by the host, see
// src/engine/gpu/kernel.rs). Structs mirror src/engine/gpu/params.rs field
// for field; functions mirror src/physics/*.rs line for line, in f32.

// The contact of two materials (physics/material.rs PairMaterial).
struct Pair {
    e_star_pa: f32,
    g_star_pa: f32,
    beta: f32,
    friction: f32,
    tangential_per_normal_damping: f32,
}

// Mirrors GpuParams (src/engine/gpu/params.rs) by name and offset: a test
// (tests/wgsl_layout.rs) compares the two through naga.
struct Params {
    gravity_m_s2: vec3<f32>,
    dt_s: f32,
    domain_min_m: vec3<f32>,
    cell_m: f32,                 // the neighbour grid's cell edge
    domain_max_m: vec3<f32>,
    skin_m: f32,                 // the Verlet list's skin (0: no list)
    grid_dims: vec3<u32>,        // cells along x, y, z
    n_cells: u32,
    n_spheres: u32,
    slots: u32,                  // contact history slots per sphere
    n_walls: u32,
    verlet_slots: u32,           // neighbour list entries per sphere (0: no list)
    law: u32,                    // LAW_HERTZ_MINDLIN, LAW_HOOKE, or 2 (relaxation)
    update_history: u32,         // 0 in the setup force evaluation only
    discharge_on: u32,
    n_materials: u32,            // particle materials (pairs: n x n, then n per wall)
    count_below_z_m: f32,
    remove_below_z_m: f32,
    characteristic_velocity_m_s: f32, // Hooke's
    relaxation_factor: f32,
}

// Mirrors GpuWall (params.rs) as Params does GpuParams. kind: 0 half-space
// (anchor = a point, shape = normal), 1 plate with a circular hole (anchor
// = centre, shape.x = radius), 2 plate with a rectangular hole (anchor =
// centre, shape.xy = half sizes), 3 surface of revolution (anchor = the
// axis at the bottom, radius_bottom_m; shape.xy = height, top radius). The
// anchor is a home cell and an offset from its centre, as a sphere's
// position: see from_anchor.
struct Wall {
    kind: u32,
    enabled: u32,
    pad0: u32,
    pad1: u32,
    anchor_cell: vec3<i32>,      // the anchor's home cell
    pad2: i32,
    anchor_offset_m: vec3<f32>,  // the anchor's offset from that cell's centre
    radius_bottom_m: f32,        // kind 3
    shape: vec4<f32>,
}

// One workgroup's partial sums (reduce.wgsl; engine/gpu/reduce.rs
// GpuPartial): three vec4s per 256 spheres.
//   energies: translational, rotational kinetic, gravitational, elastic (J)
//   mass_max: mass below the counting plane or discharged (kg), max δ/R*,
//             max speed (m/s), 0
//   tallies:  sphere-sphere contact ends, wall contacts, active, lost
struct Partial {
    energies: vec4<f32>,
    mass_max: vec4<f32>,
    tallies: vec4<u32>,
}

// One level of the prefix sum (prefix_sum.wgsl; engine/gpu/prefix_sum.rs
// GpuScanParams).
struct ScanParams {
    len: u32,
    unused0: u32,
    unused1: u32,
    unused2: u32,
}

const NO_PARTNER: u32 = 0xffffffffu;
// Sphere status, in cell_status.w's low 8 bits (status_of); the sphere's
// particle material above them (material_of; params.rs status_word).
const ACTIVE: i32 = 0;
const DISCHARGED: i32 = 1;
const LOST: i32 = 2;

fn status_of(word: i32) -> i32 {
    return word & 0xff;
}

fn material_of(word: i32) -> u32 {
    return u32(word >> 8u);
}

// The word with its status replaced, its material kept.
fn with_status(word: i32, status: i32) -> i32 {
    return (word & ~0xff) | status;
}
const LAW_HERTZ_MINDLIN: u32 = 0u;
const LAW_HOOKE: u32 = 1u;
const SQRT_FIVE_SIXTHS: f32 = 0.9128709;
const WORKGROUP: u32 = 64u;

// The row chunk a pipeline covers (buffers.rs RowChunk): its first sphere
// and how many. A kernel over per-sphere row tables (contacts.wgsl,
// neighbours.wgsl build_list) binds that chunk's rows only, row 0 being
// sphere CHUNK_FIRST, and runs once per chunk. Pipeline constants, not a
// buffer: lavapipe loads buffer values per lane, and one chunk is the
// common case. Other kernels ignore them.
override CHUNK_FIRST: u32 = 0u;
override CHUNK_COUNT: u32 = 0u;

// Sphere i's row in this chunk's tables (i is always the thread's own).
fn row_of(i: u32) -> u32 {
    return i - CHUNK_FIRST;
}

// Sphere i's texel in the state textures (buffers.rs StateTexels: rows of
// STATE_TEXEL_ROW spheres), read by the kernels that gather other spheres'
// positions: lavapipe loads a storage buffer at per-lane addresses one lane
// at a time, a texture with a vector gather (see StateTexels).
const STATE_TEXEL_ROW: u32 = 8192u;

fn state_texel(i: u32) -> vec2<u32> {
    return vec2<u32>(i % STATE_TEXEL_ROW, i / STATE_TEXEL_ROW);
}

// Linear thread index of a 2D dispatch (rows of at most 65535 workgroups).
fn thread_index(gid: vec3<u32>, groups: vec3<u32>) -> u32 {
    return gid.x + gid.y * groups.x * WORKGROUP;
}

// Positions are stored as a cell index (cell_status.xyz, i32) and an f32
// offset from that cell's centre (pos_r.xyz, |offset| <= half a cell after
// each move). Absolute f32 coordinates would lose the small increments of a
// step to round-off far from the origin; offsets keep them (as DEM-Engine
// does). Differences between spheres are formed from cell differences
// (small integers times the cell edge) plus offset differences.

fn cell_centre(p: Params, cell: vec3<i32>) -> vec3<f32> {
    return (vec3<f32>(cell) + vec3<f32>(0.5)) * p.cell_m;
}

// Position relative to the domain's minimum corner.
fn from_domain_min(p: Params, cell: vec3<i32>, offset: vec3<f32>) -> vec3<f32> {
    return cell_centre(p, cell) + offset;
}

fn absolute_position(p: Params, cell: vec3<i32>, offset: vec3<f32>) -> vec3<f32> {
    return p.domain_min_m + from_domain_min(p, cell, offset);
}

// Vector from sphere j to sphere i.
fn separation(p: Params, cell_i: vec3<i32>, offset_i: vec3<f32>, cell_j: vec3<i32>,
              offset_j: vec3<f32>) -> vec3<f32> {
    return vec3<f32>(cell_i - cell_j) * p.cell_m + (offset_i - offset_j);
}

// A sphere's position (home cell, offset) relative to a wall's anchor,
// formed as `separation` forms a pair's: from small cell differences and
// offsets, never from absolute f32 coordinates (whose ulp is 1 µm at 10 m
// from the origin, against overlaps of micrometres).
fn from_anchor(p: Params, wall: Wall, cell: vec3<i32>, offset: vec3<f32>) -> vec3<f32> {
    return separation(p, cell, offset, wall.anchor_cell, wall.anchor_offset_m);
}

struct Homed {
    cell: vec3<i32>,
    offset: vec3<f32>,
    // Cells moved, times the cell edge (to move other offsets along).
    shift: vec3<f32>,
}

// Moves a sphere whose offset left its cell into the cell it is in.
fn rehome(p: Params, cell: vec3<i32>, offset: vec3<f32>) -> Homed {
    let size = p.cell_m;
    let moved = round(offset / size);
    let shift = moved * size;
    return Homed(cell + vec3<i32>(moved), offset - shift, shift);
}

// The grid cell a sphere is binned in (its home cell, clamped to the grid).
fn grid_cell(p: Params, cell: vec3<i32>) -> u32 {
    let c = vec3<u32>(clamp(cell, vec3<i32>(0), vec3<i32>(p.grid_dims) - vec3<i32>(1)));
    return (c.z * p.grid_dims.y + c.y) * p.grid_dims.x + c.x;
}

fn cell_index(p: Params, c: vec3<u32>) -> u32 {
    return (c.z * p.grid_dims.y + c.y) * p.grid_dims.x + c.x;
}

fn inside_domain(p: Params, x: vec3<f32>) -> bool {
    return all(x >= p.domain_min_m) && all(x <= p.domain_max_m);
}

// NaN or infinity in any component, from the bits (WGSL lets compilers
// assume floats are finite, so x != x may be folded away).
fn is_finite3(x: vec3<f32>) -> bool {
    let exponent = bitcast<vec3<u32>>(x) & vec3<u32>(0x7f800000u);
    return all(exponent != vec3<u32>(0x7f800000u));
}

// scenario::escape: what becomes of a sphere at x. A non-finite position
// stays active, for the numerical-safety check to stop the run on it.
fn escape_status(p: Params, x: vec3<f32>) -> i32 {
    if (!is_finite3(x)) {
        return ACTIVE;
    }
    if (p.discharge_on != 0u && x.z < p.remove_below_z_m) {
        return DISCHARGED;
    }
    if (!inside_domain(p, x)) {
        return LOST;
    }
    return ACTIVE;
}

// physics/contact.rs: ContactKinematics.
struct Kinematics {
    normal: vec3<f32>,
    overlap: f32,
    normal_speed: f32,
    tangential_velocity: vec3<f32>,
    lever_arm: f32,
    effective_radius: f32,
    effective_mass: f32,
}

fn kinematics(normal: vec3<f32>, overlap: f32, relative_velocity: vec3<f32>, rolling: vec3<f32>,
              lever_arm: f32, effective_radius: f32, effective_mass: f32) -> Kinematics {
    let vn = dot(relative_velocity, normal);
    let tangential = relative_velocity - vn * normal;
    return Kinematics(normal, overlap, vn, tangential + cross(normal, rolling), lever_arm,
                      effective_radius, effective_mass);
}

// physics/contact.rs: sphere_wall (the sphere-sphere case is in contacts.wgsl,
// where both spheres' state is at hand).
fn sphere_wall(v: vec3<f32>, w: vec3<f32>, r: f32, m: f32, normal: vec3<f32>,
               distance: f32) -> Kinematics {
    let overlap = r - distance;
    let lever = r - 0.5 * overlap;
    return kinematics(normal, overlap, v, lever * w, lever, r, m);
}

// physics/contact.rs: Coefficients, from hertz_mindlin.rs and hooke.rs.
struct Coefficients {
    kn: f32,
    kt: f32,
    gamma_n: f32,
    gamma_t: f32,
    normal_energy: f32,
}

fn coefficients(law: u32, pair: Pair, c: Kinematics, characteristic_velocity: f32) -> Coefficients {
    if (law == LAW_HOOKE) {
        let sqrt_r = sqrt(c.effective_radius);
        let v = characteristic_velocity;
        let kn = 16.0 / 15.0 * sqrt_r * pair.e_star_pa
            * pow(15.0 * c.effective_mass * v * v / (16.0 * sqrt_r * pair.e_star_pa), 0.2);
        let gamma = -2.0 * pair.beta * sqrt(c.effective_mass * kn);
        return Coefficients(kn, kn, gamma, gamma, 0.5 * kn * c.overlap * c.overlap);
    }
    // A pair found touching by dot(Δ, Δ) < (ri + rj)² can get a slightly
    // negative overlap from a sqrt that is not exactly rounded (Vulkan
    // allows a few ulp, NVIDIA's fast path and Metal's fast math use them):
    // no overlap, not the NaN of sqrt(negative) (hertz_mindlin.rs, alike).
    let sqrt_rd = sqrt(c.effective_radius * max(c.overlap, 0.0));
    let sn = 2.0 * pair.e_star_pa * sqrt_rd;
    let st = 8.0 * pair.g_star_pa * sqrt_rd;
    let kn = 4.0 / 3.0 * pair.e_star_pa * sqrt_rd;
    let gamma_n = -2.0 * SQRT_FIVE_SIXTHS * pair.beta * sqrt(sn * c.effective_mass);
    return Coefficients(
        kn,
        st,
        gamma_n,
        gamma_n * pair.tangential_per_normal_damping,
        0.4 * kn * c.overlap * c.overlap,
    );
}

struct Response {
    force: vec3<f32>,
    torque: vec3<f32>,
    shear: vec3<f32>,
    elastic_energy: f32,
}

// physics/tangential_history.rs TangentialLaw, fixed when the pipeline is
// made (engine/gpu/contacts.rs): LIGGGHTS' history law, or the whole
// tangential force bounded by μ max(Fn, 0).
const TANGENTIAL_LIGGGHTS: u32 = 0u;
const TANGENTIAL_COULOMB: u32 = 1u;
override TANGENTIAL_LAW: u32 = TANGENTIAL_LIGGGHTS;

// physics/law.rs: ContactLaw::respond with tangential_history.rs.
fn respond(law: u32, pair: Pair, c: Kinematics, shear_old: vec3<f32>, dt: f32,
           update_history: bool, characteristic_velocity: f32) -> Response {
    let k = coefficients(law, pair, c, characteristic_velocity);
    let normal_force = k.kn * c.overlap - k.gamma_n * c.normal_speed;
    var shear = shear_old;
    if (update_history) {
        shear += c.tangential_velocity * dt;
        shear -= dot(shear, c.normal) * c.normal;
    }
    var tangential: vec3<f32>;
    if (TANGENTIAL_LAW == TANGENTIAL_COULOMB) {
        let damping = k.gamma_t * c.tangential_velocity;
        let trial = -k.kt * shear - damping;
        let coulomb_limit = pair.friction * max(normal_force, 0.0);
        if (dot(trial, trial) > coulomb_limit * coulomb_limit) {
            tangential = trial * (coulomb_limit / length(trial));
            if (update_history && k.kt > 0.0) {
                shear = -tangential / k.kt;
            }
        } else {
            tangential = trial;
        }
    } else {
        let spring = -k.kt * shear;
        let coulomb_limit = pair.friction * abs(normal_force);
        if (dot(spring, spring) > coulomb_limit * coulomb_limit) {
            tangential = spring * (coulomb_limit / length(spring));
            if (update_history) {
                shear = -tangential / k.kt;
            }
        } else {
            tangential = spring - k.gamma_t * c.tangential_velocity;
        }
    }
    return Response(
        normal_force * c.normal + tangential,
        -c.lever_arm * cross(c.normal, tangential),
        shear,
        k.normal_energy + 0.5 * k.kt * dot(shear, shear),
    );
}

// The walls, as pipeline constants of the kernels that loop over them
// (GpuData::wall_constants): how many (params.n_walls), and the kinds the
// scenario has (bit k: kind k). Lavapipe runs the code of every branch
// whatever its condition (its compute code is predicated), so a box of
// half-spaces paid for holes and cones at every wall test, and a loop
// over a count it only knows at run time is not unrolled. The
// default kinds, all of them, are right for any walls.
override N_WALLS: u32 = 0u;
override WALL_KINDS: u32 = 0xfu;

fn has_wall_kind(kind: u32) -> bool {
    return (WALL_KINDS & (1u << kind)) != 0u;
}

// physics/walls.rs: WallGeometry::proximity of the point `rel` from the
// wall's anchor (from_anchor). Returns (normal, distance); distance >=
// reach means no contact. The kinds the scenario lacks are compiled out
// (WALL_KINDS).
fn wall_proximity(wall: Wall, rel: vec3<f32>, reach: f32) -> vec4<f32> {
    let kind = wall.kind;
    let none = vec4<f32>(0.0, 0.0, 0.0, reach);
    if (has_wall_kind(0u) && kind == 0u) {
        let n = wall.shape.xyz;
        return vec4<f32>(n, dot(rel, n));
    }
    if ((has_wall_kind(1u) || has_wall_kind(2u)) && (kind == 1u || kind == 2u)) {
        let offset = rel;
        var nearest = vec3<f32>(offset.xy, 0.0);
        if (has_wall_kind(1u) && kind == 1u) {
            let radius = wall.shape.x;
            let rho = length(offset.xy);
            if (rho < radius) {
                if (rho > 0.0) {
                    nearest = vec3<f32>(offset.xy * (radius / rho), 0.0);
                } else {
                    nearest = vec3<f32>(radius, 0.0, 0.0);
                }
            }
        } else if (has_wall_kind(2u)) {
            let gap = wall.shape.xy - abs(offset.xy);
            if (gap.x > 0.0 && gap.y > 0.0) {
                if (gap.x < gap.y) {
                    nearest = vec3<f32>(select(-wall.shape.x, wall.shape.x, offset.x >= 0.0), offset.y, 0.0);
                } else {
                    nearest = vec3<f32>(offset.x, select(-wall.shape.y, wall.shape.y, offset.y >= 0.0), 0.0);
                }
            }
        }
        let d = offset - nearest;
        let distance = length(d);
        if (distance == 0.0) {
            return none;
        }
        return vec4<f32>(d / distance, distance);
    }
    // Surface of revolution.
    if (!has_wall_kind(3u)) {
        return none;
    }
    let dxy = rel.xy;
    let rho = length(dxy);
    var radial = vec3<f32>(1.0, 0.0, 0.0);
    if (rho > 0.0) {
        radial = vec3<f32>(dxy / rho, 0.0);
    }
    let ar = wall.radius_bottom_m;
    let sr = wall.shape.y - ar;
    let sz = wall.shape.x;
    let s = clamp(((rho - ar) * sr + rel.z * sz) / (sr * sr + sz * sz), 0.0, 1.0);
    let nr = rho - (ar + s * sr);
    let nz = rel.z - s * sz;
    let distance = sqrt(nr * nr + nz * nz);
    if (distance == 0.0) {
        return none;
    }
    return vec4<f32>((nr * radial + vec3<f32>(0.0, 0.0, nz)) / distance, distance);
}

//! The engine's state on the device (f32), one struct per concept. Sizes are
//! checked against the device's limits before anything is allocated.

use bytemuck::{Pod, Zeroable};
use wgpu::util::DeviceExt;

use super::context::GpuContext;
use super::dispatch::groups;
use super::params::{CellFrame, GpuParams, GpuWall};
use crate::error::GpuError;
use crate::physics::Vec3;
use crate::scenario::{GridKind, Scenario};

mod texels;
pub use texels::{StateTexels, Texels, STATE_TEXEL_BYTES_PER_SPHERE, STATE_TEXEL_ROW};

pub const USAGE: wgpu::BufferUsages = wgpu::BufferUsages::STORAGE
    .union(wgpu::BufferUsages::COPY_SRC)
    .union(wgpu::BufferUsages::COPY_DST);

pub fn storage<T: Pod>(ctx: &GpuContext, label: &str, data: &[T]) -> wgpu::Buffer {
    ctx.device
        .create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some(label),
            contents: bytemuck::cast_slice(data),
            usage: USAGE,
        })
}

pub fn zeroed(ctx: &GpuContext, label: &str, bytes: u64) -> wgpu::Buffer {
    ctx.device.create_buffer(&wgpu::BufferDescriptor {
        label: Some(label),
        size: bytes.max(16),
        usage: USAGE,
        mapped_at_creation: false,
    })
}

/// Sphere state: offset from the home cell's centre and radius, velocity
/// and inverse mass, angular velocity and inverse moment of inertia, home
/// cell and status (0 active, 1 discharged, 2 lost); `previous` (an offset
/// from the home cell) and `correction` serve the relaxation model (for the
/// DEM laws they are placeholders of one element).
pub struct GpuSpheres {
    pub pos_r: wgpu::Buffer,
    pub vel_im: wgpu::Buffer,
    pub omega_ii: wgpu::Buffer,
    pub cell_status: wgpu::Buffer,
    pub previous: wgpu::Buffer,
    pub correction: wgpu::Buffer,
    /// The scenario id of the sphere in each slot (the sorted grid moves
    /// spheres between slots).
    pub id_of: wgpu::Buffer,
}

/// Where the sorted grid writes the reordered spheres before copying them
/// back (see reorder.wgsl), and the inverse permutation.
pub struct SortedCopies {
    pub pos_r: wgpu::Buffer,
    pub vel_im: wgpu::Buffer,
    pub omega_ii: wgpu::Buffer,
    pub cell_status: wgpu::Buffer,
    pub previous: wgpu::Buffer,
    pub id_of: wgpu::Buffer,
    pub history: wgpu::Buffer,
    pub counts: wgpu::Buffer,
    pub rank: wgpu::Buffer,
}

/// The contact counts (sphere, wall) of a sphere no force pass has seen
/// yet, unlike any count of contacts: the force pass keeps the loads of a
/// sphere that touched nothing and touches nothing (contacts.wgsl), so its
/// first pass must not take a sphere for one.
pub const COUNTS_UNEVALUATED: [u32; 2] = [0, u32::MAX];

/// Per-sphere force (+ elastic energy share), torque (+ largest overlap
/// ratio), and contact counts (sphere–sphere, wall; COUNTS_UNEVALUATED
/// before the first force pass).
pub struct GpuLoads {
    pub force_e: wgpu::Buffer,
    pub torque_o: wgpu::Buffer,
    pub counts: wgpu::Buffer,
    /// [most contacts a sphere needed beyond its slots, that sphere].
    pub overflow: wgpu::Buffer,
}

/// The tangential-history table, advanced in place by the force pass (as
/// the CPU engine's, cpu/history.rs); one buffer per row chunk (see
/// `RowChunk`). A row is `slots` sphere-contact slots then one slot per
/// wall, each a vec4<u32>: the spring's f32 bits in xyz, the partner (or
/// NO_PARTNER after the last contact) in w, so one 16-byte load gives
/// both. The partners in a table of their own took 4 B more per slot.
pub struct GpuHistory {
    pub slots: Vec<wgpu::Buffer>,
}

/// A range of sphere slots whose rows of the per-sphere tables (history,
/// Verlet list: hundreds of bytes per sphere) live in buffers of their own.
/// A device caps one binding (wgpu 30 caps it at 2 GiB − 1 on Vulkan even
/// where the driver allows 4 GiB; 128 MiB on lavapipe), which caps a single
/// history table at about 4.6e6 spheres there (289 000 on lavapipe); a kernel that touches only its own
/// sphere's rows runs once per chunk instead, a pipeline per chunk with
/// `first` and `count` as its constants.
pub struct RowChunk {
    pub first: u32,
    pub count: u32,
}

/// Sphere slots per row chunk: as many rows of the widest per-sphere row
/// table as one binding holds, in whole workgroups of 64.
fn rows_per_chunk(row_bytes: u64, binding_limit: u64) -> u64 {
    (binding_limit / row_bytes.max(1)) / 64 * 64
}

/// Grid buffers: linked list (heads, next) or sorted (cell_start over the
/// cells and a bin of removed spheres, cursor, order, and the reorder
/// copies); `a` and `b` are what the contact kernel reads.
pub struct GpuGrid {
    pub kind: GridKind,
    pub a: wgpu::Buffer,
    pub b: wgpu::Buffer,
    pub cursor: Option<wgpu::Buffer>,
    pub copies: Option<SortedCopies>,
}

/// The Verlet list (shaders/neighbours.wgsl): `slots` partners per sphere
/// (GpuParams::verlet_slots; 0 = no list, then these are placeholders), one buffer
/// per row chunk, their count,
/// each sphere's position at the last build, the walls within its reach
/// from there (two words of bits), and the rebuild flag.
pub struct GpuNeighbours {
    pub list: Vec<wgpu::Buffer>,
    pub count: wgpu::Buffer,
    pub built_at: wgpu::Buffer,
    pub near_walls: wgpu::Buffer,
    pub flag: wgpu::Buffer,
    /// Indirect dispatch arguments of the rebuild kernels, written on the
    /// device each step (integrate.wgsl `plan_rebuild`): [0..3] per
    /// sphere, [3..6] per cell, then three per row chunk (its spheres); the
    /// second half holds the same for a step that rebuilds.
    pub rebuild_dispatch: wgpu::Buffer,
}

pub struct GpuData {
    pub params: wgpu::Buffer,
    pub walls: wgpu::Buffer,
    /// Every kind of contact's effective material (params.rs `pair_table`).
    pub pairs: wgpu::Buffer,
    /// How many walls, and their kinds as bits (bit k: some wall of kind
    /// k): see `wall_constants`.
    pub n_walls: u32,
    pub wall_kinds: u32,
    pub spheres: GpuSpheres,
    pub loads: GpuLoads,
    pub history: GpuHistory,
    pub grid: GpuGrid,
    pub neighbours: GpuNeighbours,
    /// On CPU adapters only (see StateTexels).
    pub texels: Option<StateTexels>,
    pub chunks: Vec<RowChunk>,
}

/// Verlet-list slots per sphere on the GPU: twice the contact slots, at
/// least 48 (a dense bed lists 10–20 within a skin of r_max / 4).
pub fn neighbour_slots(contact_slots: usize) -> usize {
    (2 * contact_slots).max(48)
}

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct Vec4([f32; 4]);

/// Sphere ids in grid-cell order (by id within a cell), the slots they are
/// uploaded to: the spheres a workgroup's threads hold are then neighbours,
/// whose partner lists and contacts are alike (threads run in lockstep) and
/// whose state shares cache lines, where in id order (the insertion's,
/// largest first) they were strangers. As the CPU engine's start in cell
/// order (engine/cpu/order.rs); the sorted grid re-sorts at every step anyway.
fn cell_order(scenario: &Scenario, frame: &CellFrame, params: &GpuParams) -> Vec<u32> {
    let dims = params.grid_dims;
    let cell_key = |x: &Vec3| {
        let (cell, _) = frame.split(x);
        let c: [u32; 3] = std::array::from_fn(|a| cell[a].clamp(0, dims[a] as i32 - 1) as u32);
        (c[2] * dims[1] + c[1]) * dims[0] + c[0]
    };
    let keys: Vec<u32> = scenario
        .spheres
        .iter()
        .map(|s| cell_key(&s.position_m))
        .collect();
    let mut order: Vec<u32> = (0..keys.len() as u32).collect();
    order.sort_by_key(|&id| keys[id as usize]);
    order
}

/// Bytes per sphere of the history table (the widest per-sphere row but
/// for a long Verlet list), and in all, for the memory check and
/// estimates; the Verlet list's rows (`verlet_list_bytes_per_sphere`, when
/// the engine keeps a list), the sorted grid's copies
/// (`sorted_copies_bytes_per_sphere`) and the state texels
/// (`STATE_TEXEL_BYTES_PER_SPHERE`, on CPU adapters) come on top.
pub fn bytes_per_sphere(slots: usize, walls: usize, relaxation: bool) -> (u64, u64) {
    let history = 16 * (slots + walls) as u64;
    let relaxation_state = if relaxation { 2 * 16 } else { 0 };
    let total = 4 * 16 + 4 + relaxation_state // spheres (with id_of)
        + 2 * 16 + 8 // loads
        + history
        + 4 // grid (next, or order)
        + 4 + 16 + 8; // list count, build position, near walls
    (history, total)
}

/// Bytes per sphere of the Verlet list's rows.
pub fn verlet_list_bytes_per_sphere(slots: usize) -> u64 {
    4 * neighbour_slots(slots) as u64
}

/// Bytes per sphere of the sorted grid's reorder copies (`SortedCopies`):
/// the sphere state, the history row, the counts, the slot's id and rank.
pub fn sorted_copies_bytes_per_sphere(slots: usize, walls: usize, relaxation: bool) -> u64 {
    let previous = if relaxation { 16 } else { 0 };
    4 * 16 + previous + 16 * (slots + walls) as u64 + 8 + 4 + 4
}

impl GpuData {
    /// Bytes of every buffer and texture the engine holds on the device.
    pub fn device_bytes(&self) -> u64 {
        let (s, l, g, v) = (&self.spheres, &self.loads, &self.grid, &self.neighbours);
        let mut buffers = vec![&self.params, &self.walls, &self.pairs];
        buffers.extend([&s.pos_r, &s.vel_im, &s.omega_ii, &s.cell_status]);
        buffers.extend([&s.previous, &s.correction, &s.id_of]);
        buffers.extend([&l.force_e, &l.torque_o, &l.counts, &l.overflow]);
        buffers.extend(&self.history.slots);
        buffers.extend([&g.a, &g.b]);
        buffers.extend(&g.cursor);
        if let Some(c) = &g.copies {
            buffers.extend([
                &c.pos_r,
                &c.vel_im,
                &c.omega_ii,
                &c.cell_status,
                &c.previous,
            ]);
            buffers.extend([&c.id_of, &c.history, &c.counts, &c.rank]);
        }
        buffers.extend(&v.list);
        buffers.extend([
            &v.count,
            &v.built_at,
            &v.near_walls,
            &v.flag,
            &v.rebuild_dispatch,
        ]);
        let texels = self.texels.as_ref().map_or(0, StateTexels::bytes);
        buffers.iter().map(|b| b.size()).sum::<u64>() + texels
    }

    /// The pipeline constants of a kernel that loops over the walls
    /// (N_WALLS, WALL_KINDS: common.wgsl).
    pub fn wall_constants(&self) -> [(&'static str, f64); 2] {
        [
            ("N_WALLS", self.n_walls as f64),
            ("WALL_KINDS", self.wall_kinds as f64),
        ]
    }

    pub fn new(
        ctx: &GpuContext,
        scenario: &Scenario,
        params: &GpuParams,
        walls: &[GpuWall],
    ) -> Result<Self, GpuError> {
        let n = scenario.spheres.len();
        let slots = scenario.run.max_contacts_per_particle;
        // The largest per-sphere buffer: the history, or the Verlet list.
        let relaxation = scenario.run.model.is_relaxation();
        let (history_row, _) = bytes_per_sphere(slots, walls.len(), relaxation);
        let row_bytes = history_row.max(4 * params.verlet_slots as u64);
        let limit = ctx
            .limits
            .max_storage_buffer_binding_size
            .min(ctx.limits.max_buffer_size);
        // Past the row tables, the widest per-sphere buffers hold a vec4.
        if 16 * n as u64 > limit {
            return Err(GpuError::TooLarge {
                what: format!("the sphere state of {n} spheres (16 B each per buffer)"),
                needed: 16 * n as u64,
                limit,
                largest_spheres: limit / 16,
            });
        }
        // The sorted grid's starts hold a cell more, and a bin of leavers.
        let cell_table_bytes = 4 * (params.n_cells as u64 + 2);
        if cell_table_bytes > limit {
            return Err(GpuError::TooManyCells {
                cells: params.n_cells as u64,
                needed: cell_table_bytes,
                limit,
            });
        }
        let per_chunk = rows_per_chunk(row_bytes, limit);
        let one_chunk = row_bytes * n as u64 <= limit;
        // The sorted grid moves rows between any two slots at every build.
        if !one_chunk && (per_chunk == 0 || scenario.run.grid == GridKind::Sorted) {
            return Err(GpuError::TooLarge {
                what: if per_chunk == 0 {
                    format!(
                        "a chunk of the history, one workgroup's 64 rows ({slots} slots + {} walls each),",
                        walls.len()
                    )
                } else {
                    format!(
                        "the tangential history of {n} spheres on the sorted grid (which moves rows between any slots; the linked-list grid splits them across buffers)"
                    )
                },
                needed: if per_chunk == 0 {
                    row_bytes * 64
                } else {
                    row_bytes * n as u64
                },
                limit,
                // Without chunks, the spheres whose rows fit in one binding.
                largest_spheres: limit / row_bytes.max(1),
            });
        }
        let per_chunk = if one_chunk {
            n.max(1) as u64
        } else {
            per_chunk
        };
        let f = |v: f64| v as f32;
        let mut pos_r = Vec::with_capacity(n);
        let mut vel_im = Vec::with_capacity(n);
        let mut omega_ii = Vec::with_capacity(n);
        let mut previous = Vec::with_capacity(n);
        let mut cell_status = Vec::with_capacity(n);
        let frame = CellFrame::new(params);
        let slot_order = cell_order(scenario, &frame, params);
        for &id in &slot_order {
            let s = &scenario.spheres[id as usize];
            let m = scenario.mass_kg(id as usize);
            let inertia = crate::physics::integrator::sphere_inertia_kg_m2(m, s.radius_m);
            let (x, v, w) = (s.position_m, s.velocity_m_s, s.angular_velocity_rad_s);
            let (mut cell, offset) = frame.split(&x);
            cell[3] = super::params::status_word(0, scenario.sphere_materials[id as usize]);
            cell_status.push(cell);
            pos_r.push(Vec4([f(offset.x), f(offset.y), f(offset.z), f(s.radius_m)]));
            vel_im.push(Vec4([f(v.x), f(v.y), f(v.z), f(1.0 / m)]));
            omega_ii.push(Vec4([f(w.x), f(w.y), f(w.z), f(1.0 / inertia)]));
            let p = offset - scenario.run.dt_s * v;
            previous.push(Vec4([f(p.x), f(p.y), f(p.z), 0.0]));
        }
        let n64 = n as u64;
        // One placeholder element each for the DEM laws.
        let relaxation_rows = if relaxation { n64 } else { 1 };
        if !relaxation {
            previous = vec![Vec4([0.0; 4])];
        }
        let stride = (slots + walls.len()) as u64;
        let cells = params.n_cells as u64;
        let chunks: Vec<RowChunk> = (0..n64.div_ceil(per_chunk).max(1))
            .map(|c| {
                let first = c * per_chunk;
                let count = per_chunk.min(n64 - first.min(n64));
                RowChunk {
                    first: first as u32,
                    count: count as u32,
                }
            })
            .collect();
        let per_chunk_buffers = |label: &str, make: &dyn Fn(&str, u64) -> wgpu::Buffer| {
            chunks
                .iter()
                .map(|c| make(&format!("{label} rows {}..", c.first), c.count as u64))
                .collect::<Vec<_>>()
        };
        // No contacts: every slot's partner NO_PARTNER, every spring zero.
        let history = GpuHistory {
            slots: per_chunk_buffers("history", &|label, rows| {
                storage(
                    ctx,
                    label,
                    &vec![[0, 0, 0, u32::MAX]; (rows * stride) as usize],
                )
            }),
        };
        let grid = match scenario.run.grid {
            GridKind::LinkedList => GpuGrid {
                kind: GridKind::LinkedList,
                a: zeroed(ctx, "heads", 4 * cells),
                b: zeroed(ctx, "next", 4 * n64),
                cursor: None,
                copies: None,
            },
            GridKind::Sorted => GpuGrid {
                kind: GridKind::Sorted,
                a: zeroed(ctx, "cell_start", 4 * (cells + 2)),
                b: zeroed(ctx, "order", 4 * n64),
                cursor: Some(zeroed(ctx, "cursor", 4 * (cells + 1))),
                copies: Some(SortedCopies {
                    pos_r: zeroed(ctx, "pos_r sorted", 16 * n64),
                    vel_im: zeroed(ctx, "vel_im sorted", 16 * n64),
                    omega_ii: zeroed(ctx, "omega_ii sorted", 16 * n64),
                    cell_status: zeroed(ctx, "cell_status sorted", 16 * n64),
                    previous: zeroed(ctx, "previous sorted", relaxation_rows * 16),
                    id_of: zeroed(ctx, "id_of sorted", 4 * n64),
                    history: zeroed(ctx, "history sorted", 16 * n64 * stride),
                    counts: zeroed(ctx, "counts sorted", 8 * n64),
                    rank: zeroed(ctx, "rank", 4 * n64),
                }),
            },
        };
        Ok(GpuData {
            n_walls: walls.len() as u32,
            wall_kinds: walls.iter().fold(0, |kinds, w| kinds | 1 << w.kind),
            params: ctx
                .device
                .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                    label: Some("params"),
                    contents: bytemuck::bytes_of(params),
                    usage: USAGE,
                }),
            walls: if walls.is_empty() {
                // One wall's worth: the shaders' binding is an array of
                // GpuWall, whose size a literal here once missed (a scene
                // without walls failed validation).
                zeroed(ctx, "walls", std::mem::size_of::<GpuWall>() as u64)
            } else {
                storage(ctx, "walls", walls)
            },
            pairs: storage(ctx, "pairs", &super::params::pair_table(scenario)),
            spheres: GpuSpheres {
                pos_r: storage(ctx, "pos_r", &pos_r),
                vel_im: storage(ctx, "vel_im", &vel_im),
                omega_ii: storage(ctx, "omega_ii", &omega_ii),
                cell_status: storage(ctx, "cell_status", &cell_status),
                previous: storage(ctx, "previous", &previous),
                correction: zeroed(ctx, "correction", relaxation_rows * 16),
                id_of: storage(ctx, "id_of", &slot_order),
            },
            loads: GpuLoads {
                force_e: zeroed(ctx, "force_e", 16 * n64),
                torque_o: zeroed(ctx, "torque_o", 16 * n64),
                counts: storage(ctx, "counts", &vec![COUNTS_UNEVALUATED; n]),
                overflow: zeroed(ctx, "overflow", 8),
            },
            history,
            grid,
            neighbours: {
                let listed = params.verlet_slots as u64;
                GpuNeighbours {
                    list: per_chunk_buffers("neighbour list", &|label, rows| {
                        zeroed(ctx, label, 4 * rows * listed)
                    }),
                    count: zeroed(ctx, "neighbour count", 4 * n64),
                    built_at: zeroed(ctx, "neighbours built at", 16 * n64),
                    near_walls: zeroed(ctx, "neighbours near walls", 8 * n64),
                    // One build so far: setup's (see below).
                    flag: storage(ctx, "neighbour flag", &[0u32, 0, 0, 1]),
                    rebuild_dispatch: {
                        let sizes = [params.n_spheres, params.n_cells]
                            .into_iter()
                            .chain(chunks.iter().map(|c| c.count));
                        let rebuilding: Vec<u32> = sizes
                            .flat_map(|threads| {
                                let (x, y) = groups(threads, 64);
                                [x, y, 1]
                            })
                            .collect();
                        // This step's arguments start as a rebuilding
                        // step's: setup (GpuEngine::new) builds the list
                        // before any drift, and each drift then plans.
                        let args: Vec<u32> = rebuilding.repeat(2);
                        ctx.device
                            .create_buffer_init(&wgpu::util::BufferInitDescriptor {
                                label: Some("rebuild dispatch"),
                                contents: bytemuck::cast_slice(&args),
                                usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::INDIRECT,
                            })
                    },
                }
            },
            texels: match ctx.state_texels {
                true => Some(StateTexels::new(ctx, n64)?),
                false => None,
            },
            chunks,
        })
    }
}

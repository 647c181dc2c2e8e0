//! Host side of shaders/contacts.wgsl: the force pass of the DEM laws, with
//! a bind group and a pipeline per row chunk (buffers.rs `RowChunk`),
//! dispatched in turn.

use super::bindings::{sphere_state, Binding, TexelUse};
use super::buffers::GpuData;
use super::context::GpuContext;
use super::dispatch::dispatch;
use super::kernel::{state_kernel_source, KernelFamily};
use crate::error::GpuError;
use crate::scenario::GridKind;

pub struct WgContacts {
    /// [c]: the pass over chunk c's spheres, and how many there are.
    compute_loads: Vec<(wgpu::ComputePipeline, u32)>,
    /// [c]: the history and Verlet-list rows of chunk c.
    bind_groups: Vec<wgpu::BindGroup>,
}

impl WgContacts {
    /// `law`: the contact law's code (GpuParams::law); `tangential`: the
    /// tangential law's (TANGENTIAL_* in common.wgsl); `verlet`:
    /// whether the engine keeps a Verlet list (GpuParams::sizes[3] > 0).
    pub fn new(
        ctx: &GpuContext,
        data: &GpuData,
        law: u32,
        tangential: u32,
        verlet: bool,
    ) -> Result<Self, GpuError> {
        let (l, h, g, nb) = (&data.loads, &data.history, &data.grid, &data.neighbours);
        let (u32s, vec4s) = ("array<u32>", "array<vec4<f32>>");
        let table = |c: usize| {
            sphere_state(data, Binding::Read)
                // Linked list: cell heads and next pointers. Sorted: cell
                // starts (the spheres are reordered by cell, so a cell is a
                // range of slots) and order.
                .read("grid_a", u32s, &g.a)
                .read("grid_b", u32s, &g.b)
                .read("walls", "array<Wall>", &data.walls)
                // Each kind of contact's effective material (params.rs
                // pair_table).
                .read("pairs", "array<Pair>", &data.pairs)
                // Slot: the spring's f32 bits in xyz, the partner
                // (NO_PARTNER past the last contact) in w (buffers.rs
                // GpuHistory); chunk c's rows only.
                .read_write("history", "array<vec4<u32>>", &h.slots[c])
                .read_write("force_e", vec4s, &l.force_e)
                .read_write("torque_o", vec4s, &l.torque_o)
                .read_write("counts", "array<vec2<u32>>", &l.counts)
                // [0]: most contacts any sphere needed beyond its slots,
                // [1]: that sphere.
                .read_write("overflow", "array<atomic<u32>, 2>", &l.overflow)
                // The Verlet list (neighbours.wgsl), with VERLET_LIST; chunk
                // c's rows only.
                .read("neighbour_list", u32s, &nb.list[c])
                .read("neighbour_count", u32s, &nb.count)
                // Walls within reach since the list's build
                // (neighbours.wgsl), with a list.
                .read("near_walls", "array<vec2<u32>>", &nb.near_walls)
                .state_texels(data.texels.as_ref(), |t| {
                    use TexelUse::{Read, Write};
                    vec![
                        (&t.pos_r, Read),
                        (&t.cell_status, Read),
                        (&t.vel_im, Read),
                        (&t.omega_ii, Read),
                        (&t.force_e, Write),
                        (&t.torque_o, Write),
                    ]
                })
        };
        let source = state_kernel_source!("contacts");
        let code = source.code(data.texels.is_some());
        let family = KernelFamily::new(&ctx.device, source.name, &code, &table(0))?;
        let sorted = (data.grid.kind == GridKind::Sorted) as u32 as f64;
        let verlet = verlet as u32 as f64;
        let bind_groups = (0..data.chunks.len())
            .map(|c| family.bind(&ctx.device, &table(c)))
            .collect();
        Ok(WgContacts {
            compute_loads: data
                .chunks
                .iter()
                .map(|c| {
                    let mut constants = vec![
                        ("GRID_SORTED", sorted),
                        ("CONTACT_LAW", law as f64),
                        ("TANGENTIAL_LAW", tangential as f64),
                        ("VERLET_LIST", verlet),
                        ("CHUNK_FIRST", c.first as f64),
                        ("CHUNK_COUNT", c.count as f64),
                    ];
                    constants.extend(data.wall_constants());
                    let pipeline = family.pipeline(&ctx.device, "compute_loads", &constants)?;
                    Ok((pipeline, c.count))
                })
                .collect::<Result<_, GpuError>>()?,
            bind_groups,
        })
    }

    /// Forces, the history advanced in place.
    pub fn compute_loads(&self, pass: &mut wgpu::ComputePass) {
        for ((pipeline, count), group) in self.compute_loads.iter().zip(&self.bind_groups) {
            dispatch(pass, pipeline, group, *count, 64);
        }
    }
}

//! The GPU engine: the CPU engine's algorithms in WGSL compute shaders (f32),
//! kernel by kernel, with all state resident on the device. The host records
//! steps and reads back only the sampled reductions and requested snapshots.
//!
//! One host file per kernel family, paired with `shaders/<name>.wgsl`:
//! `integrate`, `grid_linked_list`, `grid_sorted` (+ `prefix_sum`),
//! `contacts`, `neighbours`, `relaxation`, `reduce`, and for the sorted grid
//! `reorder` + `reorder_history` (the spheres move between slots; `id_of`
//! keeps their scenario ids, and everything read back is put in id order).
//! Each family's globals are listed once in its binding table (`bindings`);
//! what families share is in `kernel`. Buffers live in `buffers` (the state
//! texels in `buffers/texels.rs`), the structs shared with WGSL in `params`,
//! device acquisition in `context`. `GpuEngine` itself: this file
//! (construction, recording and submitting steps, the `Engine` impl),
//! `readback` (what the host reads back), `state` (checkpoints), `profile`
//! (stage timings).

pub mod bindings;
pub mod buffers;
pub mod contacts;
pub mod context;
pub mod dispatch;
pub mod grid_linked_list;
pub mod grid_sorted;
pub mod integrate;
pub mod kernel;
pub mod neighbours;
pub mod params;
pub mod prefix_sum;
mod profile;
mod readback;
pub mod reduce;
pub mod relaxation;
pub mod reorder;
pub mod reorder_history;
mod state;

pub use profile::StepProfile;

use bytemuck::Pod;

use self::buffers::GpuData;
use self::context::GpuContext;
use self::params::{CellFrame, GpuParams, GpuWall};
use super::cpu::grid::CellGrid;
use super::Engine;
use crate::error::Result;
use crate::physics::sphere::Sphere;
use crate::physics::Vec3;
use crate::record::Sample;
use crate::scenario::{GridKind, Model, Scenario};

/// Steps recorded into one compute pass and submitted together.
const STEPS_PER_SUBMIT: u32 = 256;

/// A DEM step, stage by stage (`record_step`, and `profile` times each);
/// the bool says whether the last step's second half kick is pending. As in
/// the CPU engine, that kick waits for the next step's first stage, or for
/// whatever reads the velocities first (`settle`).
type Stage = fn(&GpuEngine, &mut wgpu::ComputePass, bool);
const DEM_STAGES: [(&str, Stage); 3] = [
    ("kick and drift", |e, pass, pending| {
        e.integrate.kick_and_drift(pass, e.n, pending)
    }),
    ("grid and list", |e, pass, _| e.build_grid(pass)),
    ("forces", |e, pass, _| e.contacts.compute_loads(pass)),
];

enum GridKernels {
    LinkedList(grid_linked_list::WgLinkedList),
    Sorted(grid_sorted::WgSorted),
}

/// Whether the engine keeps a Verlet list: DEM on the linked-list grid with
/// a skin (without one, the grid is rebuilt and its cells searched every
/// step).
fn keeps_verlet_list(scenario: &Scenario) -> bool {
    matches!(scenario.run.model, Model::Dem(_))
        && scenario.run.grid == GridKind::LinkedList
        && scenario.run.neighbour_skin_m > 0.0
}

pub struct GpuEngine {
    ctx: GpuContext,
    data: GpuData,
    params: GpuParams,
    walls: Vec<GpuWall>,
    integrate: integrate::WgIntegrate,
    grid: GridKernels,
    contacts: contacts::WgContacts,
    /// The Verlet list, for DEM on the linked-list grid with a skin > 0.
    neighbours: Option<neighbours::WgNeighbours>,
    relaxation: relaxation::WgRelaxation,
    reduce: reduce::WgReduce,
    model: Model,
    n: u32,
    n_cells: u32,
    pending: Vec<wgpu::CommandBuffer>,
    /// Steps taken but not yet recorded (see `submit`).
    unrecorded_steps: u32,
    /// Steps recorded (the time of the state the next readback sees).
    step_index: u64,
    /// The recorded state's last DEM step still owes its second half kick
    /// (see `settle`).
    half_kick_pending: bool,
    /// The step whose loads and velocities the buffers hold, with state
    /// texels (see `settle`); None: not yet copied.
    dynamics_copied_at: Option<u64>,
    /// The largest speed the last sample's reduce found, and its step.
    fastest_m_s: Option<(u64, f64)>,
    dt_s: f64,
}

fn cast<T: Pod>(bytes: &[u8]) -> Vec<T> {
    bytemuck::pod_collect_to_vec(bytes)
}

/// The spring a history slot holds (its f32 bits in xyz).
fn spring_of(slot: &[u32; 4]) -> Vec3 {
    let [x, y, z, _] = slot.map(|b| f32::from_bits(b) as f64);
    Vec3::new(x, y, z)
}

impl GpuEngine {
    /// Uploads the scenario's spheres and walls and evaluates the initial
    /// forces (no history advance, as the CPU engine and LIGGGHTS do).
    pub fn new(ctx: GpuContext, scenario: &Scenario) -> Result<Self> {
        let verlet = keeps_verlet_list(scenario);
        let skin_m = if verlet {
            scenario.run.neighbour_skin_m
        } else {
            0.0
        };
        let cell_m = 2.0 * scenario.max_radius_m() + skin_m;
        let cells = CellGrid::new(&scenario.domain, cell_m);
        let verlet_slots = if verlet {
            buffers::neighbour_slots(scenario.run.max_contacts_per_particle)
        } else {
            0
        };
        let params = GpuParams::new(scenario, cell_m, cells.dims(), skin_m, verlet_slots);
        let walls: Vec<GpuWall> = scenario
            .walls
            .iter()
            .map(|w| GpuWall::new(&w.geometry, w.enabled, &CellFrame::new(&params)))
            .collect();
        let data = GpuData::new(&ctx, scenario, &params, &walls)?;
        let n = scenario.spheres.len() as u32;
        let n_cells = params.n_cells;
        let grid = match scenario.run.grid {
            GridKind::LinkedList => {
                GridKernels::LinkedList(grid_linked_list::WgLinkedList::new(&ctx, &data)?)
            }
            GridKind::Sorted => {
                let relaxation = scenario.run.model.is_relaxation();
                GridKernels::Sorted(grid_sorted::WgSorted::new(
                    &ctx, &data, n_cells, relaxation,
                )?)
            }
        };
        let mut engine = GpuEngine {
            integrate: integrate::WgIntegrate::new(&ctx, &data, verlet)?,
            contacts: contacts::WgContacts::new(
                &ctx,
                &data,
                params.law,
                params::tangential_code(scenario.run.tangential),
                verlet,
            )?,
            neighbours: if verlet {
                Some(neighbours::WgNeighbours::new(&ctx, &data)?)
            } else {
                None
            },
            relaxation: relaxation::WgRelaxation::new(&ctx, &data)?,
            reduce: reduce::WgReduce::new(&ctx, &data, n)?,
            grid,
            ctx,
            data,
            params,
            walls,
            model: scenario.run.model,
            n,
            n_cells,
            pending: Vec::new(),
            unrecorded_steps: 0,
            step_index: 0,
            half_kick_pending: false,
            dynamics_copied_at: None,
            fastest_m_s: None,
            dt_s: scenario.run.dt_s,
        };
        engine.mirror_texels();
        engine.record(|e, pass| {
            e.build_grid(pass);
            match e.model {
                Model::Dem(_) => e.contacts.compute_loads(pass),
                Model::Relaxation { .. } => e.relaxation.corrections(pass, e.n),
            }
        });
        engine.submit();
        engine.params.update_history = 1;
        engine
            .ctx
            .queue
            .write_buffer(&engine.data.params, 0, bytemuck::bytes_of(&engine.params));
        engine.ctx.wait()?;
        Ok(engine)
    }

    /// The adapter, e.g. "llvmpipe (LLVM 15.0.6, 256 bits) (Vulkan, Cpu;
    /// Mesa 22.3.6 (LLVM 15.0.6))".
    pub fn adapter(&self) -> String {
        self.ctx.describe()
    }

    /// Bytes on the device per sphere (all buffers that scale with N), on
    /// a device that keeps state texels (a CPU adapter: buffers.rs
    /// StateTexels) or not.
    pub fn bytes_per_sphere(scenario: &Scenario, texels: bool) -> u64 {
        let (slots, walls) = (scenario.run.max_contacts_per_particle, scenario.walls.len());
        let relaxation = scenario.run.model.is_relaxation();
        let copies = match scenario.run.grid {
            GridKind::LinkedList => 0,
            GridKind::Sorted => buffers::sorted_copies_bytes_per_sphere(slots, walls, relaxation),
        };
        let list = match keeps_verlet_list(scenario) {
            true => buffers::verlet_list_bytes_per_sphere(slots),
            false => 0,
        };
        let texels = match texels {
            true => buffers::STATE_TEXEL_BYTES_PER_SPHERE,
            false => 0,
        };
        buffers::bytes_per_sphere(slots, walls, relaxation).1 + list + copies + texels
    }

    fn n_walls(&self) -> usize {
        self.params.n_walls as usize
    }

    /// Whether this engine keeps state texels (buffers.rs StateTexels).
    pub fn keeps_state_texels(&self) -> bool {
        self.data.texels.is_some()
    }

    /// Bytes of the engine's buffers on the device (for tests of the
    /// estimate above).
    pub fn device_bytes(&self) -> u64 {
        self.data.device_bytes()
    }

    /// Records copies of the mirrored buffers into the state texels, after
    /// the host wrote the buffers (new, restore_state); nothing without
    /// texels.
    fn mirror_texels(&mut self) {
        let Some(t) = &self.data.texels else {
            return;
        };
        let mut encoder = self.ctx.device.create_command_encoder(&Default::default());
        t.copy_from(&mut encoder, &self.data, self.n);
        self.pending.push(encoder.finish());
    }

    fn record(&mut self, work: impl FnOnce(&Self, &mut wgpu::ComputePass)) {
        let mut encoder = self.ctx.device.create_command_encoder(&Default::default());
        {
            let mut pass = encoder.begin_compute_pass(&Default::default());
            work(self, &mut pass);
        }
        self.pending.push(encoder.finish());
    }

    /// Records the steps not yet recorded, then submits everything.
    fn submit(&mut self) {
        if self.unrecorded_steps > 0 {
            let steps = std::mem::take(&mut self.unrecorded_steps);
            self.record(|e, pass| {
                for k in 0..steps {
                    e.record_step(pass, k > 0 || e.half_kick_pending);
                }
            });
            self.step_index += steps as u64;
            self.half_kick_pending = matches!(self.model, Model::Dem(_));
        }
        if !self.pending.is_empty() {
            self.ctx.queue.submit(self.pending.drain(..));
        }
    }

    /// Submits the steps taken, then applies the pending second half kick:
    /// the velocities are then those of the step's end. Everything that
    /// reads them calls this first (a kick stage of its own in every step
    /// cost a dispatch over every sphere each step).
    /// With state texels, the buffers of the loads and the velocities are
    /// filled from their texels here too (between steps, the DEM kernels
    /// write those to the texels only: StateTexels::copy_dynamics_to), once
    /// per step reached.
    fn settle(&mut self) {
        self.submit();
        if std::mem::take(&mut self.half_kick_pending) {
            self.record(|e, pass| e.integrate.second_half(pass, e.n));
            self.submit();
        }
        let copied = self.dynamics_copied_at == Some(self.step_index);
        if let (Some(t), Model::Dem(_), false) = (&self.data.texels, self.model, copied) {
            let mut encoder = self.ctx.device.create_command_encoder(&Default::default());
            t.copy_dynamics_to(&mut encoder, &self.data, self.n);
            self.ctx.queue.submit([encoder.finish()]);
            self.dynamics_copied_at = Some(self.step_index);
        }
    }

    /// One time step; `pending`: the last step's second half kick is still
    /// to be applied (DEM).
    fn record_step(&self, pass: &mut wgpu::ComputePass, pending: bool) {
        match self.model {
            Model::Dem(_) => {
                for (_, stage) in DEM_STAGES {
                    stage(self, pass, pending);
                }
            }
            Model::Relaxation { iterations, .. } => {
                self.relaxation.predict(pass, self.n);
                for _ in 0..iterations {
                    self.build_grid(pass);
                    self.relaxation.corrections(pass, self.n);
                    self.relaxation.apply(pass, self.n);
                }
                self.relaxation.finish(pass, self.n);
                self.build_grid(pass);
                self.relaxation.corrections(pass, self.n);
            }
        }
    }

    /// Bins the spheres; the sorted grid also reorders them and the history
    /// table.
    /// With a Verlet list, the grid and the list are rebuilt only when a
    /// sphere has moved half the skin (decided on the device).
    fn build_grid(&self, pass: &mut wgpu::ComputePass) {
        match (&self.grid, &self.neighbours) {
            (GridKernels::LinkedList(g), Some(list)) => {
                g.build_indirect(pass, list.rebuild_dispatch());
                list.build(pass);
            }
            (GridKernels::LinkedList(g), None) => g.build(pass, self.n, self.n_cells),
            (GridKernels::Sorted(g), _) => g.build(pass, self.n, self.n_cells),
        }
    }
}

impl Engine for GpuEngine {
    fn name(&self) -> String {
        "gpu".to_string()
    }

    fn device(&self) -> String {
        self.adapter()
    }

    fn step(&mut self) -> Result<()> {
        // Steps are recorded in batches, one compute pass for many steps:
        // per-pass and per-submission costs dominate small systems.
        self.unrecorded_steps += 1;
        if self.unrecorded_steps >= STEPS_PER_SUBMIT {
            self.submit();
        }
        Ok(())
    }

    fn save_state(&mut self) -> Result<crate::engine::checkpoint::EngineState> {
        self.save()
    }

    fn restore_state(&mut self, state: &crate::engine::checkpoint::EngineState) -> Result<()> {
        self.restore(state)
    }

    fn set_wall_enabled(&mut self, wall: usize, enabled: bool) {
        // Steps recorded so far must run with the old walls.
        self.submit();
        self.walls[wall].enabled = enabled as u32;
        let offset = (wall * std::mem::size_of::<GpuWall>()) as u64;
        self.ctx.queue.write_buffer(
            &self.data.walls,
            offset,
            bytemuck::bytes_of(&self.walls[wall]),
        );
    }

    fn sample(&mut self) -> Result<Sample> {
        self.read_sample()
    }

    fn fastest_speed_m_s(&mut self) -> Result<f64> {
        self.submit();
        match self.fastest_m_s {
            Some((step, v)) if step == self.step_index => Ok(v),
            _ => {
                self.sample()?;
                Ok(self.fastest_m_s.map_or(0.0, |(_, v)| v))
            }
        }
    }

    fn spheres(&mut self) -> Result<Vec<(usize, Sphere)>> {
        self.read_spheres()
    }
}

//! The parameters and the wall records the kernels read, `#[repr(C)]` and
//! mirrored by name and offset by `Params`, `Wall` and `Pair` in
//! shaders/common.wgsl (reduce.rs and prefix_sum.rs declare the other two
//! structs shared with WGSL the same way). `shared_with_wgsl!` declares each with its field
//! table, and tests/wgsl_layout.rs compares that table with the layout
//! naga gives the compiled WGSL: a field added, moved or renamed on one
//! side only fails it.

use bytemuck::Pod;

use crate::physics::law::ContactLaw;
use crate::physics::material::PairMaterial;
use crate::physics::tangential_history::TangentialLaw;
use crate::physics::walls::{Hole, WallGeometry};
use crate::physics::Vec3;
use crate::scenario::{Model, Scenario};

/// A struct that the WGSL declares too, under `WGSL_NAME`.
pub trait SharedWithWgsl: Pod {
    const WGSL_NAME: &'static str;
    /// Every field's name and byte offset, in declaration order.
    fn fields() -> Vec<(&'static str, usize)>;
}

/// Declares a `#[repr(C)]`, `Pod` struct and its `SharedWithWgsl` table.
macro_rules! shared_with_wgsl {
    (
        $(#[$meta:meta])*
        pub struct $name:ident as $wgsl:literal {
            $($(#[$field_meta:meta])* pub $field:ident: $ty:ty,)*
        }
    ) => {
        $(#[$meta])*
        #[repr(C)]
        #[derive(Debug, Clone, Copy, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
        pub struct $name {
            $($(#[$field_meta])* pub $field: $ty,)*
        }

        impl $crate::engine::gpu::params::SharedWithWgsl for $name {
            const WGSL_NAME: &'static str = $wgsl;
            fn fields() -> Vec<(&'static str, usize)> {
                vec![$((stringify!($field), std::mem::offset_of!($name, $field)),)*]
            }
        }
    };
}
pub(crate) use shared_with_wgsl;

shared_with_wgsl! {
    /// A contact's effective material (physics/material.rs PairMaterial),
    /// in f32.
    pub struct GpuPair as "Pair" {
        pub e_star_pa: f32,
        pub g_star_pa: f32,
        pub beta: f32,
        pub friction: f32,
        /// Hertz–Mindlin's γt/γn, √(4G*/E*).
        pub tangential_per_normal_damping: f32,
    }
}

impl GpuPair {
    pub fn of(p: &PairMaterial) -> Self {
        GpuPair {
            e_star_pa: p.effective_youngs_pa as f32,
            g_star_pa: p.effective_shear_pa as f32,
            beta: p.damping_beta as f32,
            friction: p.friction as f32,
            tangential_per_normal_damping: p.tangential_per_normal_damping as f32,
        }
    }
}

shared_with_wgsl! {
    /// Everything a kernel needs to know of the run, built once per engine.
    pub struct GpuParams as "Params" {
        pub gravity_m_s2: [f32; 3],
        pub dt_s: f32,
        pub domain_min_m: [f32; 3],
        /// The neighbour grid's cell edge.
        pub cell_m: f32,
        pub domain_max_m: [f32; 3],
        /// The Verlet list's skin; 0 without a list.
        pub skin_m: f32,
        pub grid_dims: [u32; 3],
        pub n_cells: u32,
        pub n_spheres: u32,
        /// Contact history slots per sphere.
        pub slots: u32,
        pub n_walls: u32,
        /// Neighbour list entries per sphere; 0 without a list.
        pub verlet_slots: u32,
        /// LAW_HERTZ_MINDLIN, LAW_HOOKE or LAW_RELAXATION.
        pub law: u32,
        /// 0 in the setup force evaluation only (no history advance).
        pub update_history: u32,
        pub discharge_on: u32,
        /// Particle materials: `pairs` holds their n × n sphere pairs, then
        /// each wall's n (buffers/mod.rs `GpuData::pairs`).
        pub n_materials: u32,
        pub count_below_z_m: f32,
        pub remove_below_z_m: f32,
        /// Hooke's characteristic velocity.
        pub characteristic_velocity_m_s: f32,
        pub relaxation_factor: f32,
    }
}

const _: () = assert!(std::mem::size_of::<GpuParams>() == 112);

pub const LAW_HERTZ_MINDLIN: u32 = 0;
pub const LAW_HOOKE: u32 = 1;
pub const LAW_RELAXATION: u32 = 2;

/// The tangential law's code in common.wgsl (TANGENTIAL_LIGGGHTS,
/// TANGENTIAL_COULOMB), a pipeline constant of the force pass.
pub fn tangential_code(law: TangentialLaw) -> u32 {
    match law {
        TangentialLaw::Liggghts => 0,
        TangentialLaw::Coulomb => 1,
    }
}

impl GpuParams {
    /// The parameters of a scenario on a grid of `grid_dims` cells of
    /// `cell_m`, with a Verlet list of `verlet_slots` entries a sphere and
    /// skin `skin_m` (0 and 0 without one); history updates off, for the
    /// setup force evaluation.
    pub fn new(
        scenario: &Scenario,
        cell_m: f64,
        grid_dims: [usize; 3],
        skin_m: f64,
        verlet_slots: usize,
    ) -> Self {
        let (law, characteristic_velocity, relaxation_factor) = match scenario.run.model {
            Model::Dem(ContactLaw::HertzMindlin) => (LAW_HERTZ_MINDLIN, 0.0, 0.0),
            Model::Dem(ContactLaw::Hooke {
                characteristic_velocity_m_s,
            }) => (LAW_HOOKE, characteristic_velocity_m_s, 0.0),
            Model::Relaxation {
                relaxation_factor, ..
            } => (LAW_RELAXATION, 0.0, relaxation_factor),
        };
        let f3 = |v: Vec3| [v.x as f32, v.y as f32, v.z as f32];
        let discharge = scenario.discharge;
        // scenario::cells bounds the cells (and so each axis) below 2^30:
        // these never wrap.
        let count =
            |c: usize| u32::try_from(c).expect("scenario::cells::MAX_GRID_CELLS < u32::MAX");
        GpuParams {
            gravity_m_s2: f3(scenario.gravity_m_s2),
            dt_s: scenario.run.dt_s as f32,
            domain_min_m: f3(scenario.domain.min_m),
            cell_m: cell_m as f32,
            domain_max_m: f3(scenario.domain.max_m),
            skin_m: skin_m as f32,
            grid_dims: grid_dims.map(count),
            n_cells: count(grid_dims.iter().product()),
            n_spheres: scenario.spheres.len() as u32,
            slots: scenario.run.max_contacts_per_particle as u32,
            n_walls: scenario.walls.len() as u32,
            verlet_slots: verlet_slots as u32,
            law,
            update_history: 0,
            discharge_on: discharge.is_some() as u32,
            n_materials: scenario.particle_materials.len() as u32,
            count_below_z_m: discharge.map_or(0.0, |d| d.count_below_z_m) as f32,
            remove_below_z_m: discharge.map_or(0.0, |d| d.remove_below_z_m) as f32,
            characteristic_velocity_m_s: characteristic_velocity as f32,
            relaxation_factor: relaxation_factor as f32,
        }
    }
}

/// Where positions are measured from on the device: the domain's minimum
/// corner and the cell edge, as the f32 values the kernels use.
#[derive(Debug, Clone, Copy)]
pub struct CellFrame {
    pub origin_m: Vec3,
    pub cell_m: f64,
}

impl CellFrame {
    pub fn new(params: &GpuParams) -> Self {
        let d = params.domain_min_m;
        CellFrame {
            origin_m: Vec3::new(d[0] as f64, d[1] as f64, d[2] as f64),
            cell_m: params.cell_m as f64,
        }
    }

    /// Home cell and offset from its centre (see common.wgsl).
    pub fn split(&self, x: &Vec3) -> ([i32; 4], Vec3) {
        let cell = ((x - self.origin_m) / self.cell_m).map(f64::floor);
        let centre = self.origin_m + (cell.add_scalar(0.5)) * self.cell_m;
        ([cell.x as i32, cell.y as i32, cell.z as i32, 0], x - centre)
    }

    pub fn join(&self, cell: &[i32; 4], offset: &[f32; 4]) -> Vec3 {
        let c = Vec3::new(cell[0] as f64, cell[1] as f64, cell[2] as f64);
        let o = Vec3::new(offset[0] as f64, offset[1] as f64, offset[2] as f64);
        self.origin_m + c.add_scalar(0.5) * self.cell_m + o
    }
}

shared_with_wgsl! {
    /// One wall surface (kinds in common.wgsl's `Wall`).
    pub struct GpuWall as "Wall" {
        pub kind: u32,
        pub enabled: u32,
        pub pad0: u32,
        pub pad1: u32,
        /// The home cell of the wall's anchor point, in the frame of the
        /// spheres' cells.
        pub anchor_cell: [i32; 3],
        pub pad2: i32,
        /// The anchor's offset from that cell's centre.
        pub anchor_offset_m: [f32; 3],
        /// A surface of revolution's bottom radius.
        pub radius_bottom_m: f32,
        /// By kind: a normal, a hole's radius or half sizes, a height and
        /// top radius.
        pub shape: [f32; 4],
    }
}

const _: () = assert!(std::mem::size_of::<GpuWall>() == 64);

impl GpuWall {
    /// A wall's anchor (a half-space's point, a plate's centre, a surface
    /// of revolution's axis at its bottom) is stored as a home cell and an
    /// offset, as a sphere's position: the kernels form a sphere's position
    /// relative to it from cell differences and offsets (common.wgsl
    /// `from_anchor`), exact where absolute f32 coordinates would round a
    /// wall overlap to 1 µm at 10 m from the origin.
    pub fn new(geometry: &WallGeometry, enabled: bool, frame: &CellFrame) -> Self {
        let f = |v: f64| v as f32;
        let (kind, anchor, a_w, b) = match *geometry {
            WallGeometry::HalfSpace { point_m, normal } => (
                0,
                point_m,
                0.0,
                [f(normal.x), f(normal.y), f(normal.z), 0.0],
            ),
            WallGeometry::HoledPlate { center_m, hole } => match hole {
                Hole::Circle { radius_m } => (1, center_m, 0.0, [f(radius_m), 0.0, 0.0, 0.0]),
                Hole::Rectangle { half_x_m, half_y_m } => {
                    (2, center_m, 0.0, [f(half_x_m), f(half_y_m), 0.0, 0.0])
                }
            },
            WallGeometry::Revolution(r) => (
                3,
                Vec3::new(r.center_xy_m[0], r.center_xy_m[1], r.z_bottom_m),
                r.radius_bottom_m,
                // Its height, not the top's z: every length is relative.
                [f(r.height_m()), f(r.radius_top_m), 0.0, 0.0],
            ),
        };
        let (anchor_cell, offset) = frame.split(&anchor);
        GpuWall {
            kind,
            enabled: enabled as u32,
            pad0: 0,
            pad1: 0,
            anchor_cell: [anchor_cell[0], anchor_cell[1], anchor_cell[2]],
            pad2: 0,
            anchor_offset_m: [f(offset.x), f(offset.y), f(offset.z)],
            radius_bottom_m: f(a_w),
            shape: b,
        }
    }
}

/// The contact table of a scenario, as `pairs` binds it: the sphere pairs
/// of materials a, b at a × n + b, then wall w's pair with material m at
/// n × n + w × n + m (n particle materials).
pub fn pair_table(scenario: &Scenario) -> Vec<GpuPair> {
    let spheres = scenario.sphere_pairs.iter();
    let walls = scenario.walls.iter().flat_map(|w| w.pairs.iter());
    spheres.chain(walls).map(GpuPair::of).collect()
}

/// cell_status.w of a sphere: its status (common.wgsl ACTIVE, DISCHARGED,
/// LOST) in the low 8 bits, its particle material above them.
pub fn status_word(status: i32, material: u8) -> i32 {
    status | (i32::from(material) << 8)
}

/// The status alone of a cell_status.w (see `status_word`).
pub fn status_of(word: i32) -> i32 {
    word & 0xff
}

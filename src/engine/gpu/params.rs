//! The uniform parameters and the wall records, `#[repr(C)]` and mirrored
//! field for field by `Params` and `Wall` in shaders/common.wgsl. Every
//! field is a 16-byte vec4 so the layout is the same under WGSL's rules.

use bytemuck::{Pod, Zeroable};

use crate::physics::law::ContactLaw;
use crate::physics::material::PairMaterial;
use crate::physics::walls::{Hole, WallGeometry};
use crate::physics::Vec3;
use crate::scenario::{Model, Scenario};

#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuParams {
    pub gravity_dt: [f32; 4],
    pub domain_min_cell: [f32; 4],
    pub domain_max: [f32; 4],
    pub grid_dims: [u32; 4],
    /// Spheres, contact slots per sphere, walls, unused.
    pub sizes: [u32; 4],
    /// Law (0 Hertz–Mindlin, 1 Hooke, 2 relaxation), update history,
    /// discharge on, unused.
    pub switches: [u32; 4],
    /// Sphere–sphere E*, G*, β, friction.
    pub sphere_pair: [f32; 4],
    /// Count-below z, remove-below z, Hooke characteristic velocity,
    /// relaxation factor.
    pub extra: [f32; 4],
}

const _: () = assert!(std::mem::size_of::<GpuParams>() == 128);

pub const LAW_HERTZ_MINDLIN: u32 = 0;
pub const LAW_HOOKE: u32 = 1;
pub const LAW_RELAXATION: u32 = 2;

impl GpuParams {
    pub fn new(scenario: &Scenario, cell_m: f64, grid_dims: [usize; 3]) -> Self {
        let pair = &scenario.sphere_pair;
        let (law, characteristic_velocity, relaxation_factor) = match scenario.run.model {
            Model::Dem(ContactLaw::HertzMindlin) => (LAW_HERTZ_MINDLIN, 0.0, 0.0),
            Model::Dem(ContactLaw::Hooke {
                characteristic_velocity_m_s,
            }) => (LAW_HOOKE, characteristic_velocity_m_s, 0.0),
            Model::Relaxation {
                relaxation_factor, ..
            } => (LAW_RELAXATION, 0.0, relaxation_factor),
        };
        let g = scenario.gravity_m_s2;
        let (lo, hi) = (scenario.domain.min_m, scenario.domain.max_m);
        let discharge = scenario.discharge;
        let n_cells = grid_dims.iter().product::<usize>();
        GpuParams {
            gravity_dt: [g.x as f32, g.y as f32, g.z as f32, scenario.run.dt_s as f32],
            domain_min_cell: [lo.x as f32, lo.y as f32, lo.z as f32, cell_m as f32],
            domain_max: [hi.x as f32, hi.y as f32, hi.z as f32, 0.0],
            // scenario::cells bounds the cells (and so each axis) below
            // 2^30: these never wrap.
            grid_dims: [grid_dims[0], grid_dims[1], grid_dims[2], n_cells]
                .map(|c| u32::try_from(c).expect("scenario::cells::MAX_GRID_CELLS < u32::MAX")),
            sizes: [
                scenario.spheres.len() as u32,
                scenario.run.max_contacts_per_particle as u32,
                scenario.walls.len() as u32,
                0,
            ],
            switches: [law, 1, discharge.is_some() as u32, 0],
            sphere_pair: pair_vec(pair),
            extra: [
                discharge.map_or(0.0, |d| d.count_below_z_m) as f32,
                discharge.map_or(0.0, |d| d.remove_below_z_m) as f32,
                characteristic_velocity as f32,
                relaxation_factor as f32,
            ],
        }
    }
}

fn pair_vec(p: &PairMaterial) -> [f32; 4] {
    [
        p.effective_youngs_pa as f32,
        p.effective_shear_pa as f32,
        p.damping_beta as f32,
        p.friction as f32,
    ]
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
        let d = params.domain_min_cell;
        CellFrame {
            origin_m: Vec3::new(d[0] as f64, d[1] as f64, d[2] as f64),
            cell_m: d[3] as f64,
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

#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable)]
pub struct GpuWall {
    /// Kind (see common.wgsl), enabled, unused, unused.
    pub kind_enabled: [u32; 4],
    /// The home cell of the wall's anchor point (`a`'s position), in the
    /// frame of the spheres' cells; w unused.
    pub anchor_cell: [i32; 4],
    /// The anchor's offset from that cell's centre (xyz), and a length.
    pub a: [f32; 4],
    pub b: [f32; 4],
    /// Sphere–wall E*, G*, β, friction.
    pub pair: [f32; 4],
}

const _: () = assert!(std::mem::size_of::<GpuWall>() == 80);

impl GpuWall {
    /// A wall's anchor (a half-space's point, a plate's centre, a surface
    /// of revolution's axis at its bottom) is stored as a home cell and an
    /// offset, as a sphere's position: the kernels form a sphere's position
    /// relative to it from cell differences and offsets (common.wgsl
    /// `from_anchor`), exact where absolute f32 coordinates would round a
    /// wall overlap to 1 µm at 10 m from the origin.
    pub fn new(
        geometry: &WallGeometry,
        pair: &PairMaterial,
        enabled: bool,
        frame: &CellFrame,
    ) -> Self {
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
            kind_enabled: [kind, enabled as u32, 0, 0],
            anchor_cell,
            a: [f(offset.x), f(offset.y), f(offset.z), f(a_w)],
            b,
            pair: pair_vec(pair),
        }
    }
}

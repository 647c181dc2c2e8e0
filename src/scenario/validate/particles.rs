//! Materials, the sphere file or the generated cloud, and their checks
//! against the domain, the grid and the walls.

use std::path::Path;

use super::Validator;
use crate::error::InputError;
use crate::physics::material::Material;
use crate::physics::sphere::Sphere;
use crate::physics::walls::WallGeometry;
use crate::scenario::distribution::{SeededRng, SizeDistribution};
use crate::scenario::spec::*;
use crate::scenario::*;
use crate::spheres;

impl Validator<'_> {
    pub(super) fn material(&self, name: &str, m: &MaterialSpec) -> Result<Material, InputError> {
        let key = |k: &str| format!("materials.{name}.{k}");
        let poisson_ratio = self.finite(&key("poisson_ratio"), m.poisson_ratio)?;
        if !(0.0..0.5).contains(&poisson_ratio) {
            return Err(self.err(
                &key("poisson_ratio"),
                format!("{poisson_ratio} is outside [0, 0.5)"),
                "give a Poisson ratio in [0, 0.5)",
            ));
        }
        let restitution = self.finite(&key("restitution"), m.restitution)?;
        // Both engines take e down to 0 (β = −1, the limit of the damping's
        // formula); the exports refuse what LIGGGHTS and YADE cannot run
        // (refcodes Plan::new).
        if !(0.0..=1.0).contains(&restitution) {
            return Err(self.err(
                &key("restitution"),
                format!("{restitution} is outside [0, 1]"),
                "give a restitution coefficient in [0, 1]",
            ));
        }
        Ok(Material {
            name: name.to_string(),
            density_kg_m3: self.positive(&key("density_kg_m3"), m.density_kg_m3)?,
            youngs_modulus_pa: self.positive(&key("youngs_modulus_pa"), m.youngs_modulus_pa)?,
            poisson_ratio,
            restitution,
            friction: self.non_negative(&key("friction"), m.friction)?,
        })
    }

    /// Every particle group's spheres, numbered in the order the groups are
    /// written, with each sphere's material. A generated group keeps clear
    /// of the groups before it; a file's spheres may not overlap another
    /// group's by more than its `max_initial_overlap`.
    pub(super) fn particles(
        &self,
        groups: &[ParticlesSpec],
        materials: &[Material],
        domain: &Domain,
    ) -> Result<Particles, InputError> {
        if groups.is_empty() {
            return Err(self.err(
                "particles",
                "no particle group is given",
                "add a [particles] table (or [[particles]] tables, one per group)",
            ));
        }
        let mut out = Particles {
            spheres: Vec::new(),
            material_of: Vec::new(),
            materials: Vec::new(),
            groups: Vec::new(),
        };
        for (k, p) in groups.iter().enumerate() {
            let key = if groups.len() == 1 {
                "particles".to_string()
            } else {
                format!("particles[{k}]")
            };
            let first = out.spheres.len();
            let group_material = match &p.material {
                Some(name) => {
                    Some(self.material_named(&format!("{key}.material"), materials, name)?)
                }
                None => None,
            };
            let (spheres, file) = self.group_spheres(p, &key, k, domain, &out.spheres)?;
            for n in 0..spheres.len() {
                let material = match file.as_ref().and_then(|f| f.materials[n].as_deref()) {
                    Some(name) => {
                        let f = file.as_ref().expect("a row's material comes from a file");
                        materials.iter().find(|m| m.name == name).ok_or_else(|| {
                            InputError::line(
                                &f.path,
                                f.lines[n],
                                format!("the material column names {name:?}, which [materials] does not define"),
                                format!("use one of: {}", material_names(materials)),
                            )
                        })?
                    }
                    None => match group_material {
                        Some(m) => m,
                        None => {
                            return Err(match &file {
                                Some(f) => InputError::line(
                                    &f.path,
                                    f.lines[n],
                                    "the row names no material and its group sets none",
                                    format!(
                                        "fill the row's material column, or set {key}.material"
                                    ),
                                ),
                                None => self.err(
                                    &format!("{key}.material"),
                                    "is required for generated spheres",
                                    format!("add {key}.material = \"NAME\""),
                                ),
                            })
                        }
                    },
                };
                let index = match out.materials.iter().position(|m| m.name == material.name) {
                    Some(i) => i,
                    None => {
                        if out.materials.len() == MAX_PARTICLE_MATERIALS {
                            let what = format!(
                                "{:?} would be particle material {}, more than the {MAX_PARTICLE_MATERIALS} an engine tables",
                                material.name,
                                MAX_PARTICLE_MATERIALS + 1
                            );
                            let fix = format!(
                                "use at most {MAX_PARTICLE_MATERIALS} materials for the spheres"
                            );
                            return Err(match &file {
                                Some(f) => InputError::line(&f.path, f.lines[n], what, fix),
                                None => self.err(&format!("{key}.material"), what, fix),
                            });
                        }
                        out.materials.push(material.clone());
                        out.materials.len() - 1
                    }
                };
                out.material_of.push(index as u8);
            }
            out.groups.push(Group {
                key,
                first,
                file: file.map(|f| (f.path, f.lines)),
                overlap_limit: match p.max_initial_overlap {
                    Some(v) => v,
                    None => DEFAULT_MAX_INITIAL_OVERLAP,
                },
            });
            out.spheres.extend(spheres);
        }
        self.groups_apart(&out)?;
        Ok(out)
    }

    /// `name` among the defined materials, or an error naming `key`.
    pub(super) fn material_named<'m>(
        &self,
        key: &str,
        materials: &'m [Material],
        name: &str,
    ) -> Result<&'m Material, InputError> {
        materials.iter().find(|m| m.name == name).ok_or_else(|| {
            self.err(
                key,
                format!("no material named {name:?}"),
                format!("use one of: {}", material_names(materials)),
            )
        })
    }

    /// Refuses two spheres of different groups that overlap by more than
    /// the later group's `max_initial_overlap` of the smaller radius (a
    /// generated group cannot: it keeps clear of the earlier ones; a file
    /// may, and so may a generated group before a file).
    fn groups_apart(&self, p: &Particles) -> Result<(), InputError> {
        if p.groups.len() < 2 {
            return Ok(());
        }
        let group_of = |id: usize| p.groups.iter().rposition(|g| g.first <= id).unwrap_or(0);
        let contacts = crate::metrics::contacts::Contacts::find(&p.spheres, &[]);
        let worst = contacts
            .pairs
            .iter()
            .map(|c| (c.i.min(c.j), c.i.max(c.j), c.overlap_m))
            .filter(|&(a, b, overlap)| {
                let (ga, gb) = (group_of(a), group_of(b));
                let smaller = p.spheres[a].radius_m.min(p.spheres[b].radius_m);
                ga != gb && overlap > p.groups[gb].overlap_limit * smaller
            })
            .min_by_key(|&(a, b, _)| (b, a));
        let Some((a, b, overlap)) = worst else {
            return Ok(());
        };
        let (ga, gb) = (&p.groups[group_of(a)], &p.groups[group_of(b)]);
        let what = format!(
            "sphere {b} (group {}) overlaps sphere {a} of group {} by {overlap:.3e} m (limit {} of the smaller radius)",
            gb.key, ga.key, gb.overlap_limit
        );
        let fix = "move one of them, or list a generated group after the files it must avoid (a generated group keeps clear of the groups before it)";
        Err(match &gb.file {
            Some((path, lines)) => InputError::line(path, lines[b - gb.first], what, fix),
            None => self.err(&gb.key, what, fix),
        })
    }

    /// One group's spheres: read from its file (with each row's line and
    /// material name), or generated clear of `earlier`.
    fn group_spheres(
        &self,
        p: &ParticlesSpec,
        key: &str,
        group: usize,
        domain: &Domain,
        earlier: &[Sphere],
    ) -> Result<(Vec<Sphere>, Option<GroupFile>), InputError> {
        let generated = p.count.is_some()
            || p.distribution.is_some()
            || p.insertion.is_some()
            || p.seed.is_some();
        let spheres = match (&p.file, generated) {
            (Some(_), true) => return Err(self.err(
                key,
                "both `file` and generation keys (count, seed, distribution, insertion) are given",
                "either read spheres from `file` or generate them, not both",
            )),
            (None, false) => {
                return Err(self.err(
                    key,
                    "neither `file` nor `count` + `seed` + `distribution` + `insertion` is given",
                    "name a sphere CSV in `file`, or describe how to generate spheres",
                ))
            }
            (Some(file), false) => {
                let base = self.file.parent().unwrap_or(Path::new("."));
                let path = base.join(file);
                let (mut spheres, rows) = self.checked_sphere_file(&path, p, key, domain)?;
                realization::perturb_velocities(&mut spheres, self.realization, group);
                let file = GroupFile {
                    path,
                    lines: rows.iter().map(|r| r.line).collect(),
                    materials: rows.into_iter().map(|r| r.material).collect(),
                };
                return Ok((spheres, Some(file)));
            }
            (None, true) => self.generate(p, key, domain, earlier)?,
        };
        if p.max_initial_overlap.is_some() {
            return Err(self.err(
                &format!("{key}.max_initial_overlap"),
                "applies to a sphere `file` only (generated spheres never overlap)",
                "remove the key, or read the spheres from a file",
            ));
        }
        for (n, s) in spheres.iter().enumerate() {
            if !domain.contains(&s.position_m) {
                return Err(self.err(
                    key,
                    format!(
                        "sphere {} at {:?} m is outside the domain",
                        earlier.len() + n,
                        s.position_m.as_slice()
                    ),
                    "move it inside [domain] or enlarge the domain",
                ));
            }
        }
        Ok((spheres, None))
    }

    /// Refuses a domain whose neighbour grid (cells of the largest
    /// diameter, the smallest any engine uses) would need more than
    /// `cells::MAX_GRID_CELLS` cells.
    pub(super) fn grid_fits(&self, domain: &Domain, spheres: &[Sphere]) -> Result<(), InputError> {
        let cell_m = 2.0 * spheres.iter().map(|s| s.radius_m).fold(0.0, f64::max);
        if cells::grid_dims(&domain.min_m, &domain.max_m, cell_m).is_some() {
            return Ok(());
        }
        let count = cells::cell_count(&domain.min_m, &domain.max_m, cell_m);
        let extent = domain.max_m - domain.min_m;
        Err(self.err(
            "domain",
            format!(
                "a domain of {:.4} x {:.4} x {:.4} m in cells of {cell_m:.3e} m (the largest diameter) needs {count:.3e} grid cells, {:.3e} GiB of cell tables; at most {} cells ({} GiB) are allowed",
                extent.x,
                extent.y,
                extent.z,
                count * cells::BYTES_PER_CELL as f64 / (1u64 << 30) as f64,
                cells::MAX_GRID_CELLS,
                (cells::MAX_GRID_CELLS * cells::BYTES_PER_CELL) >> 30
            ),
            "shrink the domain to the region the spheres can reach (spheres that leave it are removed), or use larger spheres",
        ))
    }

    /// Refuses spheres that start inside a wall switched on at t = 0 by
    /// more than their group's `max_initial_overlap` of their radius (the
    /// default for a file; none for generated spheres, whose insertion
    /// region must keep clear of the walls). `run` would stop on them at
    /// t = 0; `check` and `export` must refuse them as well.
    pub(super) fn initial_wall_overlaps(
        &self,
        particles: &Particles,
        walls: &[Wall],
    ) -> Result<(), InputError> {
        let spheres = &particles.spheres;
        let enabled: Vec<(usize, WallGeometry)> = walls
            .iter()
            .enumerate()
            .filter(|(_, w)| w.enabled)
            .map(|(k, w)| (k, w.geometry))
            .collect();
        let geometries: Vec<WallGeometry> = enabled.iter().map(|(_, g)| *g).collect();
        let group_of = |id: usize| {
            let k = particles
                .groups
                .iter()
                .rposition(|g| g.first <= id)
                .unwrap_or(0);
            &particles.groups[k]
        };
        let limit = |id: usize| {
            let g = group_of(id);
            if g.file.is_some() {
                g.overlap_limit
            } else {
                0.0
            }
        };
        let contacts = crate::metrics::contacts::Contacts::find(spheres, &geometries);
        let worst = contacts
            .walls
            .iter()
            .filter(|c| c.overlap_m > limit(c.i) * spheres[c.i].radius_m)
            .min_by_key(|c| c.i);
        let Some(c) = worst else { return Ok(()) };
        let wall = &walls[enabled[c.wall].0];
        let ratio = c.overlap_m / spheres[c.i].radius_m;
        let what = format!(
            "sphere {} at {:?} m starts inside wall {:?} by {:.3e} m, {ratio:.3} of its radius (limit {})",
            c.i,
            spheres[c.i].position_m.as_slice(),
            wall.name,
            c.overlap_m,
            limit(c.i)
        );
        let group = group_of(c.i);
        Err(match &group.file {
            Some((path, lines)) => InputError::line(
                path,
                lines[c.i - group.first],
                what,
                format!("move the sphere off the wall, move the wall, or raise {}.max_initial_overlap", group.key),
            ),
            None => self.err(
                &format!("{}.insertion", group.key),
                format!("{what}: the insertion region reaches into the wall"),
                "keep the insertion region at least one largest radius clear of every wall switched on at t = 0",
            ),
        })
    }

    /// The spheres of a CSV file; a sphere outside the domain, or two that
    /// overlap more than `particles.max_initial_overlap`, is refused with
    /// its line.
    pub(super) fn checked_sphere_file(
        &self,
        path: &Path,
        p: &ParticlesSpec,
        key: &str,
        domain: &Domain,
    ) -> Result<(Vec<Sphere>, Vec<spheres::SphereRow>), InputError> {
        let rows = spheres::read_csv_with_lines(path)?;
        let limit = match p.max_initial_overlap {
            Some(v) => self.non_negative(&format!("{key}.max_initial_overlap"), v)?,
            None => DEFAULT_MAX_INITIAL_OVERLAP,
        };
        for spheres::SphereRow {
            line, sphere: s, ..
        } in &rows
        {
            if !domain.contains(&s.position_m) {
                return Err(InputError::line(
                    path,
                    *line,
                    format!(
                        "the sphere at {:?} m is outside the domain {:?} .. {:?} m",
                        s.position_m.as_slice(),
                        domain.min_m.as_slice(),
                        domain.max_m.as_slice()
                    ),
                    "move it inside the scenario's [domain], or enlarge the domain",
                ));
            }
        }
        let spheres: Vec<Sphere> = rows.iter().map(|r| r.sphere).collect();
        let contacts = crate::metrics::contacts::Contacts::find(&spheres, &[]);
        let worst = contacts
            .pairs
            .iter()
            .map(|c| {
                let smaller = spheres[c.i].radius_m.min(spheres[c.j].radius_m);
                (c, c.overlap_m / smaller)
            })
            .filter(|(_, ratio)| *ratio > limit)
            .min_by_key(|(c, _)| (c.i.min(c.j), c.i.max(c.j)));
        if let Some((c, ratio)) = worst {
            let (a, b) = (c.i.min(c.j), c.i.max(c.j));
            return Err(InputError::line(
                path,
                rows[b].line,
                format!(
                    "this sphere overlaps the one on line {} by {:.3e} m, {ratio:.3} of the smaller radius (limit {limit})",
                    rows[a].line, c.overlap_m
                ),
                format!("separate the spheres, or raise {key}.max_initial_overlap"),
            ));
        }
        Ok((spheres, rows))
    }

    pub(super) fn generate(
        &self,
        p: &ParticlesSpec,
        key: &str,
        domain: &Domain,
        earlier: &[Sphere],
    ) -> Result<Vec<Sphere>, InputError> {
        let missing = |k: &str| {
            self.err(
                &format!("{key}.{k}"),
                "is required to generate spheres",
                format!("add {key}.{k}"),
            )
        };
        let k = |name: &str| format!("{key}.{name}");
        let count = p.count.ok_or_else(|| missing("count"))?;
        if count == 0 {
            return Err(self.err(&k("count"), "0 spheres", "give at least one sphere"));
        }
        let seed = p.seed.ok_or_else(|| missing("seed"))?;
        let distribution = self.distribution(
            &k("distribution"),
            p.distribution
                .as_ref()
                .ok_or_else(|| missing("distribution"))?,
        )?;
        let ins = p.insertion.as_ref().ok_or_else(|| missing("insertion"))?;
        let (lo, hi) = self.ordered_box(&k("insertion"), ins.region_min_m, ins.region_max_m)?;
        if !domain.contains(&lo) || !domain.contains(&hi) {
            return Err(self.err(
                &k("insertion"),
                "the insertion region reaches outside the domain",
                "keep region_min_m and region_max_m inside [domain]",
            ));
        }
        let gap = self.non_negative(&k("insertion.min_gap_m"), ins.min_gap_m)?;
        let speed = self.non_negative(&k("insertion.initial_speed_m_s"), ins.initial_speed_m_s)?;
        let r_max = distribution.max_radius_m();
        let extent = hi - lo;
        if extent.min() < 2.0 * r_max {
            return Err(self.err(
                &k("insertion"),
                format!(
                    "the region ({:?} m) is narrower than the largest sphere's diameter ({} m)",
                    extent.as_slice(),
                    2.0 * r_max
                ),
                "enlarge the region or reduce the radii",
            ));
        }

        // Before drawing any radius (a huge count must not exhaust memory):
        // even the smallest spheres could not be placed beyond 45 %.
        let smallest = 4.0 / 3.0 * std::f64::consts::PI * distribution.min_radius_m().powi(3);
        let most = (0.45 * extent.x * extent.y * extent.z / smallest).floor();
        if count as f64 > most {
            return Err(self.err(
                &k("count"),
                format!("{count} spheres cannot fit in the insertion region: even at the smallest radius at most {most:.0} do"),
                format!("enlarge {key}.insertion's region, or use fewer or smaller spheres"),
            ));
        }
        let mut rng = SeededRng::for_realization(seed, self.realization);
        let radii: Vec<f64> = (0..count).map(|_| distribution.sample(&mut rng)).collect();
        // Quick refusal of hopeless requests: random sequential addition jams
        // near a solid fraction of 0.38 (monodisperse); polydispersity helps
        // a little, so refuse above 0.45 without trying.
        let solid: f64 = radii
            .iter()
            .map(|r| 4.0 / 3.0 * std::f64::consts::PI * (r + 0.5 * gap).powi(3))
            .sum();
        let fraction = solid / (extent.x * extent.y * extent.z);
        if fraction > 0.45 {
            return Err(self.err(&k("insertion"), format!("{count} spheres fill {:.0} % of the region; random sequential addition cannot place more than about 40 %", 100.0 * fraction), "enlarge the region, or use fewer or smaller spheres"));
        }
        let centres = insertion::random_sequential_addition(&radii, lo, hi, gap, ins.max_attempts, earlier, &mut rng)
            .map_err(|f| self.err(&k("insertion"), format!("sphere {} of {count} found no room after {} attempts (the region is {:.0} % full)", f.index, f.attempts, 100.0 * fraction), "enlarge the region, reduce count or min_gap_m, or raise max_attempts"))?;
        Ok(radii
            .iter()
            .zip(centres)
            .map(|(&r, c)| {
                let mut s = Sphere::at_rest(c, r);
                if speed > 0.0 {
                    s.velocity_m_s = speed * insertion::random_direction(&mut rng);
                }
                s
            })
            .collect())
    }

    pub(super) fn distribution(
        &self,
        key: &str,
        d: &DistributionSpec,
    ) -> Result<SizeDistribution, InputError> {
        let k = |name: &str| format!("{key}.{name}");
        let range = |min: f64, max: f64| -> Result<(), InputError> {
            self.positive(&k("min_m"), min)?;
            self.positive(&k("max_m"), max)?;
            if min > max {
                return Err(self.err(
                    &k("min_m"),
                    format!("min_m = {min} is above max_m = {max}"),
                    "give min_m <= max_m",
                ));
            }
            Ok(())
        };
        Ok(match d {
            DistributionSpec::Uniform { min_m, max_m } => {
                range(*min_m, *max_m)?;
                SizeDistribution::Uniform {
                    min_m: *min_m,
                    max_m: *max_m,
                }
            }
            DistributionSpec::Lognormal {
                median_m,
                sigma,
                min_m,
                max_m,
            } => {
                range(*min_m, *max_m)?;
                let d = SizeDistribution::Lognormal {
                    median_m: self.positive(&k("median_m"), *median_m)?,
                    sigma: self.positive(&k("sigma"), *sigma)?,
                    min_m: *min_m,
                    max_m: *max_m,
                };
                if d.acceptance() < 1e-3 {
                    return Err(self.err(
                        &k("min_m"),
                        format!(
                            "only {:.1e} of the lognormal lies within [min_m, max_m]",
                            d.acceptance()
                        ),
                        "widen the cut-offs around median_m",
                    ));
                }
                d
            }
            DistributionSpec::Discrete {
                radii_m,
                weights,
                by,
            } => {
                if radii_m.is_empty() || radii_m.len() != weights.len() {
                    return Err(self.err(
                        &k("radii_m"),
                        format!("{} radii and {} weights", radii_m.len(), weights.len()),
                        "give one weight per radius, at least one of each",
                    ));
                }
                for r in radii_m {
                    self.positive(&k("radii_m"), *r)?;
                }
                for w in weights {
                    self.non_negative(&k("weights"), *w)?;
                }
                if weights.iter().sum::<f64>() <= 0.0 {
                    return Err(self.err(
                        &k("weights"),
                        "all weights are zero",
                        "give at least one positive weight",
                    ));
                }
                match by {
                    WeightBasis::Count => {
                        SizeDistribution::discrete_by_count(radii_m.clone(), weights)
                    }
                    WeightBasis::Mass => {
                        SizeDistribution::discrete_by_mass(radii_m.clone(), weights)
                    }
                }
            }
        })
    }
}

/// The most particle materials a scenario may use (an engine keeps a table
/// of their pairs).
pub const MAX_PARTICLE_MATERIALS: usize = 16;

/// Every group's spheres, with their materials.
pub(super) struct Particles {
    pub spheres: Vec<Sphere>,
    /// Index into `materials` of each sphere.
    pub material_of: Vec<u8>,
    /// The particle materials, in the order the spheres first use them.
    pub materials: Vec<Material>,
    pub groups: Vec<Group>,
}

/// Where a group's spheres came from, for errors that name them.
pub(super) struct Group {
    /// `particles`, or `particles[k]` for the k-th of several.
    pub key: String,
    /// The id of its first sphere.
    pub first: usize,
    /// Its sphere file and each sphere's line, if read from one.
    pub file: Option<(std::path::PathBuf, Vec<u64>)>,
    /// Its `max_initial_overlap` (the default where not given).
    pub overlap_limit: f64,
}

/// A group's sphere file: its path, and each row's line and material name.
struct GroupFile {
    path: std::path::PathBuf,
    lines: Vec<u64>,
    materials: Vec<Option<String>>,
}

fn material_names(materials: &[Material]) -> String {
    materials
        .iter()
        .map(|m| m.name.as_str())
        .collect::<Vec<_>>()
        .join(", ")
}

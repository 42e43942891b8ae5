//! The split cylindrical shear box and the specimen prepared in it layer by layer.
//!
//! **Box** (axis `z`, origin at the centre of the bottom plate): a bottom plate (plane `z = 0`)
//! and a lower ring (cylinder `0 ≤ z ≤ H/2`) that move together when shearing; an upper ring
//! (cylinder from `z = H/2` up) that stays fixed; a top plate (plane, normal `−z`) for compaction
//! and the servo-held normal stress. The rims meet at the split plane `z = H/2`; each carries a flat
//! ring face (the lower one facing up, the upper one facing down, radial extent from the inner
//! radius outwards by the largest shear displacement plus a grain) so grains cannot leave
//! through the gap the shear opens between them — the faces stand for the ring walls' thickness.
//! Walls are frictionless (materials/table1.toml). The rings' inner edges act through the end
//! circles of the finite cylinders (`src/engine/wall.rs`), continuous with the surface and the
//! ring faces, so a sphere straddling the split plane is held from the first touch.
//!
//! **Preparation** (paper §3.1): for each of the `layers` layers, the layer's solid volume
//! `(1 − n_target)·π R²·H/layers` is split by the rubber **mass** fraction `w` into sand and
//! rubber (`V_r/V_s = (w/ρ_r)/((1 − w)/ρ_s)`), drawn as grains (equivalent diameters uniform by
//! number in the configured range, shapes at random from the templates, random orientation) and
//! fibres (random direction), shuffled, and placed one by one at random without overlapping any
//! sphere already there, in a region above the previous layer (three layer heights tall at first,
//! raised when a body does not fit after many tries). The top plate then moves down at the
//! compaction speed to the layer's target height `k·H/layers`, with gravity and friction off
//! (so the packing can rearrange), stopping early if the plate stress reaches the cap (a layer
//! that jams above its target is reported, never forced). Gravity and friction come on after the
//! last layer.
//!
//! Fibre masses: a fibre's spheres overlap, so each sphere gets the density
//! `ρ_r·V_union/(n·V_sphere)`, making the fibre's mass `ρ_r` times its real (union) volume; the
//! mass fraction and the porosity are both computed from these volumes and masses.

use super::config::{ShearConfig, Variant};
use crate::engine::clump::{self, InertiaRule, MassProperties};
use crate::engine::state::{BodySpec, State};
use crate::engine::wall::{Wall, WallMotion, WallShape};
use crate::engine::world::{MaterialTable, Params, World};
use crate::engine::{Quat, Vec3};
use crate::physics::bond::parallel_bond::{BondParams, Section};
use crate::physics::contact::{PairLaw, Rolling, Tangential};
use rand::seq::SliceRandom;
use rand::Rng;
use std::collections::HashMap;
use std::f64::consts::PI;

/// A grain shape at unit equivalent-volume diameter: member spheres about the shape's centroid
/// and the clump's (union) volume.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct GrainShape {
    pub name: String,
    pub spheres: Vec<(Vec3, f64)>,
    /// Mass properties of the clump at unit size and unit density.
    pub unit: MassProperties,
}

impl GrainShape {
    pub fn new(name: String, spheres: Vec<(Vec3, f64)>) -> Self {
        let unit = clump::mass_properties(&spheres, 1.0, InertiaRule::default());
        GrainShape {
            name,
            spheres,
            unit,
        }
    }
}

/// Indices of the box walls in `World::walls`.
#[derive(Debug, Clone, Copy, serde::Serialize, serde::Deserialize)]
pub struct BoxWalls {
    pub bottom: usize,
    pub lower_ring: usize,
    pub lower_rim: usize,
    pub upper_ring: usize,
    pub upper_rim: usize,
    pub top: usize,
}

impl BoxWalls {
    /// The walls that move with the lower half.
    pub fn lower(&self) -> [usize; 3] {
        [self.bottom, self.lower_ring, self.lower_rim]
    }
    /// The fixed upper half (whose reaction gives the shear force).
    pub fn upper(&self) -> [usize; 2] {
        [self.upper_ring, self.upper_rim]
    }
}

/// What the preparation reached, layer by layer.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct LayerReport {
    pub layer: u32,
    pub grains: usize,
    pub fibres: usize,
    pub target_height_m: f64,
    pub reached_height_m: f64,
    /// True when the plate stopped at the stress cap above the target.
    pub jammed: bool,
    pub insertion_top_m: f64,
    pub steps: u64,
    /// `run.dt_rule = "adaptive"`: the steps the layer took.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub adaptive_steps: Option<AdaptiveSteps>,
}

/// The time steps of one layer's compaction under `run.dt_rule = "adaptive"`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct AdaptiveSteps {
    /// Seconds: the smallest, the largest and the mean (the layer's simulated time over its steps).
    pub dt_min: f64,
    pub dt_max: f64,
    pub dt_mean: f64,
    /// Builds of the near lists (with the Verlet lists or on their own) at which the critical
    /// step of their pairs was below the bound's, so that the bound's step was taken.
    pub floored_builds: u64,
}

impl std::fmt::Display for AdaptiveSteps {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        write!(
            f,
            "dt {:.3e}–{:.3e} s, mean {:.3e} s (the bound's taken at {} list builds)",
            self.dt_min, self.dt_max, self.dt_mean, self.floored_builds
        )
    }
}

/// Per-body bookkeeping the analysis needs.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct BodyInfo {
    pub rubber: bool,
    /// Solid volume (clump union, sphere, or the fibre's share of its union volume).
    pub volume: f64,
    /// Summed member-sphere volume (PFC's count for clumps; equal to `volume` for a sphere).
    pub pebble_volume: f64,
}

/// The prepared specimen.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct Specimen {
    pub world: World,
    pub walls: BoxWalls,
    pub bodies: Vec<BodyInfo>,
    pub layers: Vec<LayerReport>,
    pub sand_material: u16,
    pub rubber_material: u16,
    /// The laws with friction (and rolling resistance if configured), used from consolidation on.
    pub final_materials: MaterialTable,
    pub dt_critical: f64,
    pub dt_what: String,
    pub fibre_density: f64,
}

fn uniform_rotation<R: Rng>(rng: &mut R) -> Quat {
    // Shoemake's method: a uniformly distributed unit quaternion from three uniforms.
    let (u1, u2, u3): (f64, f64, f64) = (rng.gen(), rng.gen(), rng.gen());
    let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
    let (t2, t3) = (2.0 * PI * u2, 2.0 * PI * u3);
    Quat::from_quaternion(nalgebra::Quaternion::new(
        b * t3.cos(),
        a * t2.sin(),
        a * t2.cos(),
        b * t3.sin(),
    ))
}

fn unit_vector<R: Rng>(rng: &mut R) -> Vec3 {
    let z: f64 = rng.gen_range(-1.0..1.0);
    let phi: f64 = rng.gen_range(0.0..2.0 * PI);
    let s = (1.0 - z * z).sqrt();
    Vec3::new(s * phi.cos(), s * phi.sin(), z)
}

/// Mass properties of one sphere.
pub fn sphere_props(c: Vec3, r: f64, density: f64) -> MassProperties {
    let volume = 4.0 / 3.0 * PI * r.powi(3);
    let mass = density * volume;
    let i = 0.4 * mass * r * r;
    MassProperties {
        volume,
        mass,
        centre: c,
        inertia: nalgebra::Matrix3::identity() * i,
        principal_moments: Vec3::new(i, i, i),
        principal_frame: Quat::identity(),
    }
}

/// A grain template scaled to diameter `d`, rotated by `q` and placed at `x`, density `rho`:
/// member spheres (global) and exact mass properties (scaled from the unit template, so no
/// integration per grain).
pub fn place_grain(
    g: &GrainShape,
    d: f64,
    q: &Quat,
    x: &Vec3,
    rho: f64,
) -> (Vec<(Vec3, f64)>, MassProperties) {
    let u = &g.unit;
    let spheres = g
        .spheres
        .iter()
        .map(|(c, r)| (x + q.transform_vector(&((c - u.centre) * d)), r * d))
        .collect();
    let s3 = rho * d.powi(3);
    let s5 = rho * d.powi(5);
    let rot = q.to_rotation_matrix();
    let props = MassProperties {
        volume: u.volume * d.powi(3),
        mass: u.mass * s3,
        centre: *x,
        inertia: rot.matrix() * u.inertia * rot.matrix().transpose() * s5,
        principal_moments: u.principal_moments * s5,
        principal_frame: q * u.principal_frame,
    };
    (spheres, props)
}

/// Spatial hash of sphere centres, for the overlap checks of the insertion. (A few lines; the
/// engine's pair grid builds all pairs at once, which is not what a one-by-one insertion needs.)
struct Hash {
    cell: f64,
    map: HashMap<(i64, i64, i64), Vec<(Vec3, f64)>>,
}

impl Hash {
    fn new(cell: f64) -> Self {
        Hash {
            cell,
            map: HashMap::new(),
        }
    }
    fn key(&self, x: &Vec3) -> (i64, i64, i64) {
        (
            (x.x / self.cell).floor() as i64,
            (x.y / self.cell).floor() as i64,
            (x.z / self.cell).floor() as i64,
        )
    }
    fn insert(&mut self, x: Vec3, r: f64) {
        let k = self.key(&x);
        self.map.entry(k).or_default().push((x, r));
    }
    /// True when a sphere at `x` of radius `r` (≤ half a cell) overlaps a stored one.
    fn overlaps(&self, x: &Vec3, r: f64) -> bool {
        let (i, j, k) = self.key(x);
        for a in i - 1..=i + 1 {
            for b in j - 1..=j + 1 {
                for c in k - 1..=k + 1 {
                    if let Some(v) = self.map.get(&(a, b, c)) {
                        for (y, ry) in v {
                            let s = r + ry;
                            if (x - y).norm_squared() < s * s {
                                return true;
                            }
                        }
                    }
                }
            }
        }
        false
    }
}

/// The box walls for a specimen of diameter `d`, height `h`, for shear displacements up to
/// `u_max` and spheres up to `r_max`.
pub fn box_walls(d: f64, h: f64, u_max: f64, r_max: f64, wall: u16) -> (Vec<Wall>, BoxWalls) {
    let r = 0.5 * d;
    let half = 0.5 * h;
    let rim_out = r + u_max + 4.0 * r_max;
    let z = Vec3::z();
    let walls = vec![
        Wall::new(
            "bottom",
            WallShape::Plane {
                point: Vec3::zeros(),
                normal: z,
            },
            WallMotion::Fixed,
            wall,
        ),
        Wall::new(
            "lower_ring",
            WallShape::Cylinder {
                base: Vec3::zeros(),
                axis: z,
                radius: r,
                height: half,
            },
            WallMotion::Fixed,
            wall,
        ),
        Wall::new(
            "lower_rim",
            WallShape::Annulus {
                centre: Vec3::new(0.0, 0.0, half),
                normal: z,
                inner: r,
                outer: rim_out,
            },
            WallMotion::Fixed,
            wall,
        ),
        Wall::new(
            "upper_ring",
            WallShape::Cylinder {
                base: Vec3::new(0.0, 0.0, half),
                axis: z,
                radius: r,
                height: 50.0 * h,
            },
            WallMotion::Fixed,
            wall,
        ),
        Wall::new(
            "upper_rim",
            WallShape::Annulus {
                centre: Vec3::new(0.0, 0.0, half),
                normal: -z,
                inner: r,
                outer: rim_out,
            },
            WallMotion::Fixed,
            wall,
        ),
        Wall::new(
            "top",
            WallShape::Plane {
                point: Vec3::new(0.0, 0.0, 3.0 * h),
                normal: -z,
            },
            WallMotion::Fixed,
            wall,
        ),
    ];
    (
        walls,
        BoxWalls {
            bottom: 0,
            lower_ring: 1,
            lower_rim: 2,
            upper_ring: 3,
            upper_rim: 4,
            top: 5,
        },
    )
}

/// The table without friction and rolling resistance (assembly).
pub fn frictionless(m: &MaterialTable) -> MaterialTable {
    let mut t = m.clone();
    for l in t.laws.iter_mut().flatten() {
        let Tangential::Coulomb { kappa, .. } = l.tangential;
        l.tangential = Tangential::Coulomb { kappa, mu: 0.0 };
        l.rolling = None;
    }
    t
}

/// Rolling resistance on every pair that involves `sand`.
pub fn with_rolling(m: &MaterialTable, sand: u16, mu_r: f64) -> MaterialTable {
    let mut t = m.clone();
    let n = t.len();
    for a in 0..n {
        for b in 0..n {
            if a == sand as usize || b == sand as usize {
                if let Some(l) = t.laws[a * n + b].as_mut() {
                    l.rolling = Some(Rolling::Rrlinear { mu_r });
                }
            }
        }
    }
    t
}

/// Largest normal stiffness a sphere of radius `r` and material `a` can meet.
fn k_max(m: &MaterialTable, a: u16, r: f64, partners: &[(u16, f64)], wall: u16) -> f64 {
    let mut k: f64 = m
        .law(a, wall)
        .map(|l: &PairLaw| l.dt_stiffness(r, None))
        .unwrap_or(0.0);
    for &(b, rb) in partners {
        if let Some(l) = m.law(a, b) {
            k = k
                .max(l.dt_stiffness(r, Some(rb)))
                .max(l.dt_stiffness(r, Some(r)));
        }
    }
    k
}

/// Critical time step of the specimen's bodies, with what sets it.
///
/// Per body: translation `√(m/Σk)` and rotation `√(I_min/Σ k·(|arm| + r)²)`, with `Σ` over the
/// member spheres and `k` the stiffest contact each can meet — as if every member touched at once,
/// an upper bound on the body's stiffness. With two bodies sharing each contact, the largest
/// eigenfrequency of the linearised system is bounded (Gershgorin) by `√(2·Σk/m)`, so the
/// leapfrog is stable for `dt < 2/√(2Σk/m) = √2 × critical`: a safety factor up to ~1 is still
/// stable for undamped linear contacts; the presets use 0.6. Checked for the smallest grain of
/// each template and for a fibre sphere (contacts plus bonds).
#[allow(clippy::too_many_arguments)]
pub fn critical_dt(
    m: &MaterialTable,
    shapes: &[GrainShape],
    variant: Variant,
    d_min: f64,
    d_max: f64,
    sand: u16,
    rubber: u16,
    wall: u16,
    fibre_r: f64,
    fibre_density: f64,
    bond: &BondParams,
) -> (f64, String) {
    let rho_s = m.density[sand as usize];
    let mut best = (f64::INFINITY, String::new());
    let r_big = 0.5 * d_max;
    for g in shapes {
        let q = Quat::identity();
        let (sph, props) = if variant == Variant::Clumps {
            place_grain(g, d_min, &q, &Vec3::zeros(), rho_s)
        } else {
            let r = (3.0 * g.unit.volume * d_min.powi(3) / (4.0 * PI)).cbrt();
            (
                vec![(Vec3::zeros(), r)],
                sphere_props(Vec3::zeros(), r, rho_s),
            )
        };
        let partners = [(sand, r_big), (rubber, fibre_r)];
        let (mut ks, mut kr) = (0.0, 0.0);
        for (c, r) in &sph {
            let k = k_max(m, sand, *r, &partners, wall);
            ks += k;
            let arm = (c - props.centre).norm() + r;
            kr += k * arm * arm;
        }
        let t = (props.mass / ks)
            .sqrt()
            .min((props.principal_moments.min() / kr).sqrt());
        if t < best.0 {
            best = (
                t,
                format!(
                    "the smallest grain of shape '{}' ({} spheres, d = {:.2} mm)",
                    g.name,
                    sph.len(),
                    d_min * 1e3
                ),
            );
        }
    }
    // A fibre sphere: contacts and the two bonds of a middle sphere.
    let mass = fibre_density * 4.0 / 3.0 * PI * fibre_r.powi(3);
    let sec = Section::new(bond, fibre_r, fibre_r);
    let k = k_max(
        m,
        rubber,
        fibre_r,
        &[(sand, 0.05 * d_min), (rubber, fibre_r)],
        wall,
    ) + 2.0 * bond.kn_bar.max(bond.ks_bar) * sec.area;
    let i_s = 0.4 * mass * fibre_r * fibre_r;
    let kb = 2.0 * bond.kn_bar * sec.i;
    let t = (mass / k).sqrt().min((i_s / kb).sqrt());
    if t < best.0 {
        best = (t, "a fibre sphere (contacts and bonds)".into());
    }
    best
}

/// Builds the empty box world and the body lists; the layers are added by [`add_layer`].
pub struct Builder<'a> {
    pub cfg: &'a ShearConfig,
    pub shapes: &'a [GrainShape],
    pub rng: rand_pcg::Pcg64,
    pub fibre_density: f64,
    fibre_union: f64,
}

/// Sand grains and fibres to place in one layer.
enum Piece {
    Grain { shape: usize, d: f64 },
    Fibre,
}

impl<'a> Builder<'a> {
    pub fn new(cfg: &'a ShearConfig, shapes: &'a [GrainShape], rho_r: f64) -> Self {
        use rand::SeedableRng;
        let f = &cfg.fibre;
        let r = 0.5 * f.width.0;
        let span = f.length.0 - f.width.0;
        let step = span / (f.spheres - 1) as f64;
        let members: Vec<(Vec3, f64)> = (0..f.spheres)
            .map(|k| (Vec3::new(step * k as f64, 0.0, 0.0), r))
            .collect();
        let fibre_union = clump::mass_properties(&members, 1.0, InertiaRule::default()).volume;
        let fibre_density = rho_r * fibre_union / (f.spheres as f64 * 4.0 / 3.0 * PI * r.powi(3));
        Builder {
            cfg,
            shapes,
            rng: rand_pcg::Pcg64::seed_from_u64(cfg.run.seed),
            fibre_density,
            fibre_union,
        }
    }

    /// The volume a grain counts for the porosity target.
    fn grain_volume(&self, shape: usize, d: f64) -> f64 {
        let g = &self.shapes[shape];
        let solid = g.unit.volume * d.powi(3);
        // Counted as for the clump whatever the variant, so the spheres variants draw the same
        // grains (count and sizes, same random sequence) as the clumps they replace.
        match self.cfg.specimen.porosity_counts {
            super::config::PorosityCounts::Pebbles => g
                .spheres
                .iter()
                .map(|s| 4.0 / 3.0 * PI * (s.1 * d).powi(3))
                .sum(),
            super::config::PorosityCounts::Solid => solid,
        }
    }

    /// The volume a fibre counts for the porosity target.
    fn fibre_volume(&self) -> f64 {
        match self.cfg.specimen.porosity_counts {
            super::config::PorosityCounts::Pebbles => {
                let f = &self.cfg.fibre;
                f.spheres as f64 * 4.0 / 3.0 * PI * (0.5 * f.width.0).powi(3)
            }
            super::config::PorosityCounts::Solid => self.fibre_union,
        }
    }

    /// Inserts the bodies of layer `k` (0-based) between `z_lo` and a region top it chooses;
    /// returns (grains, fibres, region top).
    pub fn add_layer(
        &mut self,
        world: &mut World,
        info: &mut Vec<BodyInfo>,
        k: u32,
        z_lo: f64,
        sand: u16,
        rubber: u16,
    ) -> Result<(usize, usize, f64), String> {
        let cfg = self.cfg;
        let s = &cfg.specimen;
        let r_box = 0.5 * cfg.box_.diameter.0;
        let h_layer = cfg.box_.height.0 / s.layers as f64;
        let solid = (1.0 - s.porosity) * PI * r_box * r_box * h_layer;
        let (rho_s, rho_r) = (
            world.materials.density[sand as usize],
            world.materials.density[rubber as usize],
        );
        let w = s.rubber_fraction;
        // True volumes: V_r/V_s = (w/ρ_r)/((1 − w)/ρ_s). The target counts volume by the
        // porosity convention: counted = a_s·V_s + a_r·V_r, with a_s, a_r the counted/true volume
        // ratios of a grain (mean over the templates) and of a fibre.
        let ratio = (w / rho_r) / ((1.0 - w) / rho_s);
        let a_s = (0..self.shapes.len())
            .map(|k| self.grain_volume(k, 1.0) / self.shapes[k].unit.volume)
            .sum::<f64>()
            / self.shapes.len().max(1) as f64;
        let a_r = self.fibre_volume() / self.fibre_union;
        let v_sand = solid / (a_s + ratio * a_r);
        let mut pieces = Vec::new();
        let mut vs = 0.0;
        let (dmin, dmax) = (s.grain_size_min.0, s.grain_size_max.0);
        while vs < v_sand {
            let shape = self.rng.gen_range(0..self.shapes.len().max(1));
            let d = if dmax > dmin {
                self.rng.gen_range(dmin..dmax)
            } else {
                dmin
            };
            let v = self.shapes[shape].unit.volume * d.powi(3);
            // Stop at the grain that brings the total closest to the target.
            if vs + v > v_sand && (vs + v - v_sand) > (v_sand - vs) {
                break;
            }
            vs += v;
            pieces.push(Piece::Grain { shape, d });
        }
        // Rubber from the sand actually drawn, so the mass fraction is met as closely as whole
        // fibres allow.
        let nf = (ratio * vs / self.fibre_union).round() as usize;
        for _ in 0..nf {
            pieces.push(Piece::Fibre);
        }
        pieces.shuffle(&mut self.rng);
        // Overlap hash of every sphere already there.
        let sp = &world.state.spheres;
        let r_max_sph = sp
            .radius
            .iter()
            .cloned()
            .fold(0.5 * cfg.fibre.width.0, f64::max)
            .max(0.5 * dmax);
        let mut hash = Hash::new(2.0 * r_max_sph);
        for (x, r) in sp.pos.iter().zip(&sp.radius) {
            hash.insert(*x, *r);
        }
        let mut z_hi = z_lo + 3.0 * h_layer;
        let (mut ng, mut nfib) = (0, 0);
        let gap = 1e-3 * dmin;
        for p in &pieces {
            let mut placed = false;
            for _grow in 0..60 {
                for _try in 0..400 {
                    let Some((sph, body)) = self.candidate(p, r_box, z_lo, z_hi, rho_s, gap) else {
                        continue;
                    };
                    if sph.iter().any(|(x, r)| hash.overlaps(x, r + gap)) {
                        continue;
                    }
                    for (x, r) in &sph {
                        hash.insert(*x, *r);
                    }
                    match body {
                        Some((spheres, props, vol)) => {
                            let spec = BodySpec {
                                spheres,
                                material: sand,
                                velocity: Vec3::zeros(),
                                omega: Vec3::zeros(),
                                blocked: 0,
                            };
                            world.state.add_body(&spec, &props);
                            let pebbles = spec
                                .spheres
                                .iter()
                                .map(|s| 4.0 / 3.0 * PI * s.1.powi(3))
                                .sum();
                            info.push(BodyInfo {
                                rubber: false,
                                volume: vol,
                                pebble_volume: pebbles,
                            });
                            ng += 1;
                        }
                        None => {
                            let first = world.state.spheres.len() as u32;
                            let n = sph.len() as u32;
                            let share = self.fibre_union / n as f64;
                            for (x, r) in &sph {
                                let spec = BodySpec {
                                    spheres: vec![(*x, *r)],
                                    material: rubber,
                                    velocity: Vec3::zeros(),
                                    omega: Vec3::zeros(),
                                    blocked: 0,
                                };
                                world
                                    .state
                                    .add_body(&spec, &sphere_props(*x, *r, self.fibre_density));
                                info.push(BodyInfo {
                                    rubber: true,
                                    volume: share,
                                    pebble_volume: 4.0 / 3.0 * PI * r.powi(3),
                                });
                            }
                            world.add_fibre(first, n);
                            nfib += 1;
                        }
                    }
                    placed = true;
                    break;
                }
                if placed {
                    break;
                }
                z_hi += 0.5 * h_layer;
            }
            if !placed {
                return Err(format!(
                    "layer {}: a body could not be placed without overlap up to {:.2} mm",
                    k + 1,
                    z_hi * 1e3
                ));
            }
        }
        Ok((ng, nfib, z_hi))
    }

    /// A random placement of piece `p`: its spheres, and for a grain the body's spheres, mass
    /// properties and volume (`None` for a fibre); `None` when a sphere would stick out of the
    /// region.
    #[allow(clippy::type_complexity)]
    fn candidate(
        &mut self,
        p: &Piece,
        r_box: f64,
        z_lo: f64,
        z_hi: f64,
        rho_s: f64,
        gap: f64,
    ) -> Option<(
        Vec<(Vec3, f64)>,
        Option<(Vec<(Vec3, f64)>, MassProperties, f64)>,
    )> {
        let x = loop {
            let (a, b): (f64, f64) = (self.rng.gen_range(-1.0..1.0), self.rng.gen_range(-1.0..1.0));
            if a * a + b * b <= 1.0 {
                break Vec3::new(a * r_box, b * r_box, self.rng.gen_range(z_lo..z_hi));
            }
        };
        let inside = |sph: &[(Vec3, f64)]| {
            sph.iter().all(|(c, r)| {
                (c.x * c.x + c.y * c.y).sqrt() + r + gap <= r_box
                    && c.z - r - gap >= z_lo
                    && c.z + r + gap <= z_hi
            })
        };
        match p {
            Piece::Grain { shape, d } => {
                let q = uniform_rotation(&mut self.rng);
                let g = &self.shapes[*shape];
                let (sph, props, vol) = match self.cfg.specimen.variant {
                    Variant::Clumps => {
                        let (s, pr) = place_grain(g, *d, &q, &x, rho_s);
                        let v = pr.volume;
                        (s, pr, v)
                    }
                    Variant::Spheres | Variant::SpheresRolling => {
                        let v = g.unit.volume * d.powi(3);
                        let r = (3.0 * v / (4.0 * PI)).cbrt();
                        (vec![(x, r)], sphere_props(x, r, rho_s), v)
                    }
                };
                if !inside(&sph) {
                    return None;
                }
                Some((sph.clone(), Some((sph, props, vol))))
            }
            Piece::Fibre => {
                let f = &self.cfg.fibre;
                let dir = unit_vector(&mut self.rng);
                let r = 0.5 * f.width.0;
                let span = f.length.0 - f.width.0;
                let step = span / (f.spheres - 1) as f64;
                let sph: Vec<(Vec3, f64)> = (0..f.spheres)
                    .map(|k| (x + dir * (-0.5 * span + step * k as f64), r))
                    .collect();
                if !inside(&sph) {
                    return None;
                }
                Some((sph, None))
            }
        }
    }
}

/// An empty world in the box, frictionless, no gravity.
pub fn empty_world(
    walls: Vec<Wall>,
    materials: MaterialTable,
    dt: f64,
    damping: f64,
    skin: f64,
    bond: BondParams,
) -> World {
    let params = Params {
        dt,
        gravity: Vec3::zeros(),
        damping,
        skin,
        rotation: Default::default(),
    };
    let mut w = World::new(State::default(), walls, frictionless(&materials), params);
    w.bonds.params = bond;
    w
}

/// Moves the split plane of the box to height `z` (rings and rim faces), before shearing.
pub fn set_split(w: &mut World, walls: &BoxWalls, z: f64) {
    if let WallShape::Cylinder { height, .. } = &mut w.walls[walls.lower_ring].shape {
        *height = z;
    }
    if let WallShape::Cylinder { base, .. } = &mut w.walls[walls.upper_ring].shape {
        base.z = z;
    }
    for k in [walls.lower_rim, walls.upper_rim] {
        if let WallShape::Annulus { centre, .. } = &mut w.walls[k].shape {
            centre.z = z;
        }
    }
    w.rebuild_lists();
}

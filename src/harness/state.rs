//! The exported initial state, `state.json`: everything another code needs to start from the
//! identical state and record the same quantities (the format is documented in
//! `reference/README.md`).
//!
//! Numbers are written by `serde_json`, whose float output is the shortest decimal that reads
//! back to the same `f64` (Python's `json` reads it back bit-exactly), so both codes start from
//! identical bits. Conventions: SI units; the orientation quaternion `(w, x, y, z)` rotates the
//! body's principal frame into the global frame; velocities are the leapfrog half-step values
//! `v(−½)`, `ω(−½)` (the state the first step starts from, as in YADE); a clump member's velocity
//! is `V + ω × (x_member − X)`.

use super::probe::Column;
use super::yade_map::{MapError, YadeMapping};
use crate::engine::integrate::RotationScheme;
use crate::engine::wall::{WallMotion, WallShape};
use crate::engine::world::World;
use crate::engine::Vec3;
use crate::physics::bond::parallel_bond::LinearPart;
use crate::physics::contact::{Normal, PairLaw, StiffnessRule, Tangential};
use serde::Serialize;

/// Format tag written into every `state.json`.
pub const FORMAT: &str = "sandrubber-state/1";

fn a3(v: &Vec3) -> [f64; 3] {
    [v.x, v.y, v.z]
}

/// `kn`, `ks`, `μ` of one contact type at one pair of radii (`r2 = None`: a wall).
#[derive(Debug, Clone, Serialize)]
pub struct Resolved {
    pub r1: f64,
    pub r2: Option<f64>,
    pub kn: f64,
    pub ks: f64,
    pub mu: f64,
}

/// One contact type: a pair of materials (sphere–sphere) or a material and a wall.
#[derive(Debug, Clone, Serialize)]
pub struct PairExport {
    /// `"sphere-sphere"` or `"sphere-wall"`.
    pub contact: &'static str,
    pub materials: [String; 2],
    /// Wall name for `sphere-wall`.
    pub wall: Option<String>,
    pub normal: Normal,
    pub tangential: Tangential,
    /// The rule, in words and formula.
    pub rule: String,
    /// The values at the extreme radii present (all combinations when few radii occur).
    pub resolved: Vec<Resolved>,
}

#[derive(Debug, Clone, Serialize)]
pub struct SphereExport {
    pub id: usize,
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub r: f64,
    /// Clump id (index into `clumps`), or −1 for a free sphere.
    pub clump: i64,
    /// Body id (our body index; probes refer to it).
    pub body: usize,
    pub material: String,
    pub density: f64,
    pub vx: f64,
    pub vy: f64,
    pub vz: f64,
    pub wx: f64,
    pub wy: f64,
    pub wz: f64,
    /// Mass and principal moment of a free sphere (`ρ·4/3·π·r³`, `2/5·m·r²` as computed by our
    /// engine); `None` for clump members.
    pub mass: Option<f64>,
    pub inertia: Option<f64>,
    /// Blocked degrees of freedom, YADE spelling (`xyzXYZ`).
    pub blocked: String,
}

#[derive(Debug, Clone, Serialize)]
pub struct ClumpExport {
    pub id: usize,
    pub body: usize,
    /// Member sphere ids, in order.
    pub members: Vec<usize>,
    /// Exact mass of the union of the members (our `clump_inertia` rule), kg.
    pub mass: f64,
    /// Centre of mass, m.
    pub centre: [f64; 3],
    /// Principal moments, ascending, kg·m².
    pub inertia: [f64; 3],
    /// Principal frame → global frame, `(w, x, y, z)`.
    pub orientation: [f64; 4],
    /// Inertia tensor about the centre in global axes (`R·diag(I)·Rᵀ`), kg·m².
    pub inertia_tensor: [[f64; 3]; 3],
    /// Velocity of the centre `V(−½)`, angular velocity `ω(−½)` and angular momentum
    /// `L = R·diag(I)·Rᵀ·ω` (global frame; YADE's aspherical integrator needs `L` set).
    pub velocity: [f64; 3],
    pub omega: [f64; 3],
    pub angular_momentum: [f64; 3],
    pub blocked: String,
}

#[derive(Debug, Clone, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum MotionExport {
    Fixed,
    Velocity {
        velocity: [f64; 3],
    },
    Servo {
        direction: [f64; 3],
        target: f64,
        gain: f64,
        max_speed: f64,
    },
}

#[derive(Debug, Clone, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum ShapeExport {
    /// Infinite plane; `normal` (unit) points into the granular domain.
    Plane { point: [f64; 3], normal: [f64; 3] },
    Cylinder {
        base: [f64; 3],
        axis: [f64; 3],
        radius: f64,
        height: f64,
    },
    /// Flat ring face; `normal` (unit) points into the domain.
    Annulus {
        centre: [f64; 3],
        normal: [f64; 3],
        inner: f64,
        outer: f64,
    },
}

#[derive(Debug, Clone, Serialize)]
pub struct WallExport {
    pub id: usize,
    pub name: String,
    pub material: String,
    pub shape: ShapeExport,
    pub motion: MotionExport,
}

/// One parallel bond (our incremental PFC linear parallel bond, `physics::bond::parallel_bond`):
/// stiffnesses of the whole section, `kn = k̄n·A'`, `ks = k̄s·A'`, `kr = k̄n·I`, `ktw = k̄s·J`.
#[derive(Debug, Clone, Serialize)]
pub struct BondExport {
    pub id: usize,
    /// Sphere ids `(a, b)`, `a < b`.
    pub spheres: [usize; 2],
    /// Bond radius `R̄ = λ̄·min(r1, r2)`.
    pub radius: f64,
    pub kn: f64,
    pub ks: f64,
    pub kr: f64,
    pub ktw: f64,
    /// Overlap `r1 + r2 − d` when the bond was made (reference of the linear part).
    pub reference_overlap: f64,
    /// How the linear contact acts between the bonded spheres (`compression`, `bilateral`, `none`).
    pub linear_part: String,
}

/// A constant external load on a body (`World::external`), added every step.
#[derive(Debug, Clone, Serialize)]
pub struct LoadExport {
    pub body: usize,
    pub force: [f64; 3],
    pub moment: [f64; 3],
}

#[derive(Debug, Clone, Serialize)]
pub struct FibreExport {
    pub id: usize,
    /// Sphere ids along the fibre.
    pub spheres: Vec<usize>,
    /// Bond ids along the fibre.
    pub bonds: Vec<usize>,
    pub rest_length: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct MaterialExport {
    pub name: String,
    pub density: f64,
}

/// The whole file.
#[derive(Debug, Clone, Serialize)]
pub struct StateFile {
    pub format: &'static str,
    pub case: String,
    pub title: String,
    pub seed: u64,
    pub dt: f64,
    /// Steps to run; rows are recorded at steps `0, k, 2k, …` (`k = record_every`) and the last.
    pub steps: u64,
    pub record_every: u64,
    /// Steps between VTK frames (first and last always written).
    pub vtk_every: u64,
    pub gravity: [f64; 3],
    /// Local (Cundall) damping ratio, on gravity too (YADE `NewtonIntegrator(damping=…)`).
    pub damping: f64,
    pub rotation_scheme: RotationScheme,
    pub materials: Vec<MaterialExport>,
    pub pairs: Vec<PairExport>,
    pub spheres: Vec<SphereExport>,
    pub clumps: Vec<ClumpExport>,
    pub walls: Vec<WallExport>,
    /// Parallel bonds between fibre neighbours (left out without fibres, so the states of the
    /// cases without fibres are unchanged).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub bonds: Vec<BondExport>,
    /// Fibres: their spheres and bonds in order (left out without fibres).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub fibres: Vec<FibreExport>,
    /// Constant external loads on bodies (left out when there are none).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub loads: Vec<LoadExport>,
    /// The PI servo of a plate (case 9; left out otherwise), see
    /// [`super::shear_case::ServoExport`].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub servo: Option<super::shear_case::ServoExport>,
    /// The history columns (`step`, `time_s` first, then these).
    pub probes: Vec<Column>,
    /// Parameters for YADE (Method A), when the case maps exactly.
    pub yade: Option<YadeMapping>,
    /// Why the case cannot be mapped onto YADE (then `yade` is null).
    pub yade_unmapped: Option<String>,
}

/// The rule of a law in words and formula.
pub fn rule_text(law: &PairLaw) -> String {
    let n = match law.normal {
        Normal::Linear {
            e_star,
            rule: StiffnessRule::Yade,
        } => format!(
            "kn = 2·E*·r1·r2/(r1 + r2), plane: kn = E*·r (rule \"yade\", E* = {e_star:e} Pa)"
        ),
        Normal::Linear {
            e_star,
            rule: StiffnessRule::Pfc,
        } => format!(
            "kn = π·min(r1, r2)²·E*/(r1 + r2), plane: kn = π·r·E* (rule \"pfc\", E* = {e_star:e} Pa)"
        ),
        Normal::LinearFixed { kn } => format!("kn = {kn:e} N/m (linear_fixed)"),
        Normal::Hertz { e_star, poisson } => format!(
            "Fn = 4/3·E*·√R*·δ^1.5 (hertz, E* = {e_star:e} Pa, ν = {poisson:e}; ks from Mindlin's ratio)"
        ),
    };
    let Tangential::Coulomb { kappa, mu } = law.tangential;
    format!(
        "{n}; ks = kn/κ (κ = {kappa:e}); |Fs| ≤ μ·Fn (μ = {mu:e}); kn, ks fixed when the contact forms"
    )
}

fn blocked_text(mask: u8) -> String {
    use crate::engine::state::dof;
    [
        (dof::X, 'x'),
        (dof::Y, 'y'),
        (dof::Z, 'z'),
        (dof::RX, 'X'),
        (dof::RY, 'Y'),
        (dof::RZ, 'Z'),
    ]
    .iter()
    .filter(|(m, _)| mask & m != 0)
    .map(|(_, c)| *c)
    .collect()
}

/// Radii worth listing for a material: all distinct radii when at most 4, else min and max.
fn listed_radii(world: &World, m: u16) -> Vec<f64> {
    let sp = &world.state.spheres;
    let mut r: Vec<f64> = sp
        .radius
        .iter()
        .zip(&sp.material)
        .filter(|(_, &mm)| mm == m)
        .map(|(&r, _)| r)
        .collect();
    r.sort_by(f64::total_cmp);
    r.dedup();
    if r.len() > 4 {
        vec![r[0], r[r.len() - 1]]
    } else {
        r
    }
}

/// Builds the export of `world` (its initial state) for case `case`.
#[allow(clippy::too_many_arguments)]
pub fn export(
    world: &World,
    case: &str,
    title: &str,
    seed: u64,
    steps: u64,
    record_every: u64,
    vtk_every: u64,
    probes: &[Column],
) -> StateFile {
    let mats = &world.materials;
    let st = &world.state;
    let (sp, bd) = (&st.spheres, &st.bodies);
    let mut used: Vec<u16> = sp.material.clone();
    used.sort_unstable();
    used.dedup();
    let mut pairs = Vec::new();
    for (ia, &a) in used.iter().enumerate() {
        for &b in &used[ia..] {
            let Some(law) = mats.law(a, b) else { continue };
            let (ra, rb) = (listed_radii(world, a), listed_radii(world, b));
            let mut resolved = Vec::new();
            for (i, &r1) in ra.iter().enumerate() {
                for (j, &r2) in rb.iter().enumerate() {
                    if a == b && j < i {
                        continue;
                    }
                    let p = law.birth(r1, Some(r2));
                    resolved.push(Resolved {
                        r1,
                        r2: Some(r2),
                        kn: p.kn,
                        ks: p.ks,
                        mu: p.mu,
                    });
                }
            }
            pairs.push(PairExport {
                contact: "sphere-sphere",
                materials: [
                    mats.names[a as usize].clone(),
                    mats.names[b as usize].clone(),
                ],
                wall: None,
                normal: law.normal,
                tangential: law.tangential,
                rule: rule_text(law),
                resolved,
            });
        }
        for w in &world.walls {
            let Some(law) = mats.law(a, w.material) else {
                continue;
            };
            let resolved = listed_radii(world, a)
                .into_iter()
                .map(|r| {
                    let p = law.birth(r, None);
                    Resolved {
                        r1: r,
                        r2: None,
                        kn: p.kn,
                        ks: p.ks,
                        mu: p.mu,
                    }
                })
                .collect();
            pairs.push(PairExport {
                contact: "sphere-wall",
                materials: [
                    mats.names[a as usize].clone(),
                    mats.names[w.material as usize].clone(),
                ],
                wall: Some(w.name.clone()),
                normal: law.normal,
                tangential: law.tangential,
                rule: rule_text(law),
                resolved,
            });
        }
    }
    // Clump ids in body order.
    let clump_bodies: Vec<usize> = (0..bd.len()).filter(|&b| bd.is_clump(b)).collect();
    let clump_of_body = |b: usize| clump_bodies.iter().position(|&c| c == b);
    let spheres = (0..sp.len())
        .map(|s| {
            let b = sp.body[s] as usize;
            let clump = clump_of_body(b);
            let w = bd.omega[b];
            let m = sp.material[s] as usize;
            SphereExport {
                id: s,
                x: sp.pos[s].x,
                y: sp.pos[s].y,
                z: sp.pos[s].z,
                r: sp.radius[s],
                clump: clump.map_or(-1, |c| c as i64),
                body: b,
                material: mats.names[m].clone(),
                density: mats.density[m],
                vx: sp.vel[s].x,
                vy: sp.vel[s].y,
                vz: sp.vel[s].z,
                wx: w.x,
                wy: w.y,
                wz: w.z,
                mass: clump.is_none().then_some(bd.mass[b]),
                inertia: clump.is_none().then_some(bd.inertia[b].x),
                blocked: blocked_text(bd.blocked[b]),
            }
        })
        .collect();
    let clumps = clump_bodies
        .iter()
        .enumerate()
        .map(|(c, &b)| {
            let (first, n) = bd.members[b];
            let q = bd.ori[b];
            let r = q.to_rotation_matrix();
            let t = r.matrix()
                * nalgebra::Matrix3::from_diagonal(&bd.inertia[b])
                * r.matrix().transpose();
            ClumpExport {
                id: c,
                body: b,
                members: (first as usize..(first + n) as usize).collect(),
                mass: bd.mass[b],
                centre: a3(&bd.pos[b]),
                inertia: a3(&bd.inertia[b]),
                orientation: [q.w, q.i, q.j, q.k],
                inertia_tensor: [
                    [t[(0, 0)], t[(0, 1)], t[(0, 2)]],
                    [t[(1, 0)], t[(1, 1)], t[(1, 2)]],
                    [t[(2, 0)], t[(2, 1)], t[(2, 2)]],
                ],
                velocity: a3(&bd.vel[b]),
                omega: a3(&bd.omega[b]),
                angular_momentum: a3(&bd.ang_mom[b]),
                blocked: blocked_text(bd.blocked[b]),
            }
        })
        .collect();
    let walls = world
        .walls
        .iter()
        .enumerate()
        .map(|(k, w)| WallExport {
            id: k,
            name: w.name.clone(),
            material: mats.names[w.material as usize].clone(),
            shape: match &w.shape {
                WallShape::Plane { point, normal } => ShapeExport::Plane {
                    point: a3(point),
                    normal: a3(normal),
                },
                WallShape::Cylinder {
                    base,
                    axis,
                    radius,
                    height,
                } => ShapeExport::Cylinder {
                    base: a3(base),
                    axis: a3(axis),
                    radius: *radius,
                    height: *height,
                },
                WallShape::Annulus {
                    centre,
                    normal,
                    inner,
                    outer,
                } => ShapeExport::Annulus {
                    centre: a3(centre),
                    normal: a3(normal),
                    inner: *inner,
                    outer: *outer,
                },
            },
            motion: match &w.motion {
                WallMotion::Fixed => MotionExport::Fixed,
                WallMotion::Velocity(v) => MotionExport::Velocity { velocity: a3(v) },
                WallMotion::Servo {
                    direction,
                    target,
                    gain,
                    max_speed,
                } => MotionExport::Servo {
                    direction: a3(direction),
                    target: *target,
                    gain: *gain,
                    max_speed: *max_speed,
                },
            },
        })
        .collect();
    let bp = &world.bonds.params;
    let linear_part = match bp.linear_part {
        LinearPart::Compression => "compression",
        LinearPart::Bilateral => "bilateral",
        LinearPart::None => "none",
    };
    let bonds = world
        .bonds
        .pairs
        .iter()
        .zip(&world.bonds.state)
        .enumerate()
        .map(|(k, (&(i, j), b))| BondExport {
            id: k,
            spheres: [i as usize, j as usize],
            radius: b.section.radius,
            kn: bp.kn_bar * b.section.area,
            ks: bp.ks_bar * b.section.area,
            kr: bp.kn_bar * b.section.i,
            ktw: bp.ks_bar * b.section.j,
            reference_overlap: b.reference_overlap,
            linear_part: linear_part.to_string(),
        })
        .collect();
    let fibres = world
        .fibres
        .iter()
        .enumerate()
        .map(|(k, f)| FibreExport {
            id: k,
            spheres: (f.first_sphere as usize..(f.first_sphere + f.spheres) as usize).collect(),
            bonds: (f.first_bond as usize..(f.first_bond + f.spheres - 1) as usize).collect(),
            rest_length: f.rest_length,
        })
        .collect();
    let mapping = YadeMapping::new(world);
    StateFile {
        format: FORMAT,
        case: case.to_string(),
        title: title.to_string(),
        seed,
        dt: world.params.dt,
        steps,
        record_every,
        vtk_every,
        gravity: a3(&world.params.gravity),
        damping: world.params.damping,
        rotation_scheme: world.params.rotation,
        materials: mats
            .names
            .iter()
            .zip(&mats.density)
            .map(|(n, &d)| MaterialExport {
                name: n.clone(),
                density: d,
            })
            .collect(),
        pairs,
        spheres,
        clumps,
        walls,
        bonds,
        fibres,
        loads: world
            .external
            .iter()
            .map(|&(b, f, m)| LoadExport {
                body: b as usize,
                force: a3(&f),
                moment: a3(&m),
            })
            .collect(),
        servo: None,
        probes: probes.to_vec(),
        yade: mapping.as_ref().ok().cloned(),
        yade_unmapped: mapping.err().map(|e: MapError| e.to_string()),
    }
}

impl StateFile {
    /// Pretty JSON text (what is written to `state.json` and hashed into the provenance).
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("the state serialises")
    }
}

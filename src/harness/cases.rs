//! The cross-check cases: each a scenario (TOML text, read by [`crate::io::config::from_str`]
//! exactly like a user's file), the history columns it records, and per reference code the
//! quantities compared with their tolerances and the reason for each tolerance.
//!
//! All contact laws use the stiffness rule `"yade"` (`kn = 2·E*·r1·r2/(r1 + r2)`, plane
//! `kn = E*·r`), which YADE's Ip2 reproduces exactly from material parameters (see
//! [`super::yade_map`]), and `hooke/stiffness` in LIGGGHTS reproduces with the same `kn` (one
//! radius per case there). Values are SI; the scenarios are generated with shortest round-trip
//! float formatting, so the numbers below are the numbers simulated.

use super::probe::{Axis, Column, Lattice, Probe, QComp, WallSum};
use crate::engine::state::dof;
use crate::engine::world::World;
use crate::engine::{Quat, Vec3};

/// A reference code.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Code {
    Yade,
    Liggghts,
}

impl Code {
    /// Lower-case name used in file names (`yade_history.csv`).
    pub fn key(self) -> &'static str {
        match self {
            Code::Yade => "yade",
            Code::Liggghts => "liggghts",
        }
    }
    /// Display name.
    pub fn name(self) -> &'static str {
        match self {
            Code::Yade => "YADE",
            Code::Liggghts => "LIGGGHTS",
        }
    }
    /// The executable.
    pub fn program(self) -> &'static str {
        match self {
            Code::Yade => "yade",
            Code::Liggghts => "liggghts",
        }
    }
    /// The reference history file name.
    pub fn history_file(self) -> String {
        format!("{}_history.csv", self.key())
    }
}

/// One compared quantity.
#[derive(Debug, Clone)]
pub struct Check {
    /// History column.
    pub column: &'static str,
    /// Pass when the max relative difference is at most this (ensembles: at most
    /// `max(tolerance, relative spread)`, see [`Kind::Ensemble`]).
    pub tolerance: f64,
    /// Why the tolerance is what it is, or the known cause of a difference.
    pub note: &'static str,
}

/// A reference code of a case and what is compared against it.
#[derive(Debug, Clone)]
pub struct Reference {
    pub code: Code,
    /// File name of the script (in `yade_scripts/`, or `yade_scripts/liggghts/`).
    pub script: &'static str,
    pub checks: Vec<Check>,
}

/// Deterministic history, or a statistical case over seeds.
#[derive(Debug, Clone)]
pub enum Kind {
    /// One run per code from the identical state; histories compared step by step.
    Deterministic,
    /// One run per seed and code. Compared: the ensemble means of each quantity over the last
    /// `window` fraction of the run. Tolerance: the larger of the check's tolerance and the
    /// *spread*, `max(range_ours, range_ref)`, the largest max−min over the seeds of one code of
    /// the per-seed window means, all relative to `|mean_ref|`.
    Ensemble { seeds: &'static [u64], window: f64 },
    /// One run per seed and code, compared as curves: each run's history is cut into `bins`
    /// equal intervals of steps (step 0 left out) and averaged in each; per bin, the ensemble
    /// means of the two codes are compared. `max rel` is the largest difference of the bin means
    /// over `S = max_b |⟨ref⟩_b|`, `RMS rel` their RMS; tolerance `max(check tolerance, spread)`
    /// with spread the largest range over the seeds of one code in any bin, over `S`.
    Curves { seeds: &'static [u64], bins: usize },
}

/// One cross-check case.
#[derive(Debug, Clone)]
pub struct Case {
    pub id: &'static str,
    /// Number in the harness issue (1, 2a, …).
    pub number: &'static str,
    pub title: &'static str,
    /// What it tests and how it is set up.
    pub about: &'static str,
    pub kind: Kind,
    /// Part of the default selection (the others run with `--all` or by name).
    pub quick: bool,
    /// Steps between VTK frames of our run and of the YADE run.
    pub vtk_every: u64,
    /// Scenario TOML for a seed.
    pub scenario: fn(u64) -> String,
    /// What the scenario text cannot say, set in code on the built world before the state is
    /// exported (blocked DOFs, prescribed velocities, external loads).
    pub setup: fn(&mut World),
    /// Instead of `scenario` and `setup`: a specimen made by one of our scenarios for a seed
    /// (case 9: prepared and consolidated by the shear scenario), with its run length and the
    /// servo of its top plate.
    pub prepared: Option<fn(u64) -> Result<super::shear_case::Prepared, String>>,
    pub columns: Vec<Column>,
    pub references: Vec<Reference>,
}

impl Case {
    /// The seeds to run (one for deterministic cases).
    pub fn seeds(&self) -> Vec<u64> {
        match &self.kind {
            Kind::Deterministic => vec![0],
            Kind::Ensemble { seeds, .. } | Kind::Curves { seeds, .. } => seeds.to_vec(),
        }
    }
    pub fn reference(&self, code: Code) -> Option<&Reference> {
        self.references.iter().find(|r| r.code == code)
    }
}

const RHO: f64 = 2650.0;
const R: f64 = 1e-3;

/// Materials "glass" (spheres) and "plate" (walls), rule "yade", κ = 1.25.
fn materials(e_star: f64, mu_ss: f64, mu_sw: f64) -> String {
    format!(
        r#"materials = "none"
[[material]]
name = "glass"
density = {RHO:e}
[[material]]
name = "plate"
density = 7850.0
[[pair]]
materials = ["glass", "glass"]
normal = {{ model = "linear", e_star = {e_star:e}, rule = "yade" }}
tangential = {{ model = "coulomb", kappa = 1.25, mu = {mu_ss:e} }}
[[pair]]
materials = ["glass", "plate"]
normal = {{ model = "linear", e_star = {e_star:e}, rule = "yade" }}
tangential = {{ model = "coulomb", kappa = 1.25, mu = {mu_sw:e} }}
"#
    )
}

fn floor_wall() -> &'static str {
    r#"[[wall]]
name = "floor"
material = "plate"
shape = { kind = "plane", point = [0.0, 0.0, 0.0], normal = [0.0, 0.0, 1.0] }
"#
}

/// Mass of a sphere as our engine computes it (`ρ·4/3·π·r³`).
fn sphere_mass(r: f64) -> f64 {
    RHO * (4.0 / 3.0 * std::f64::consts::PI * r.powi(3))
}

fn v(x: f64, y: f64, z: f64) -> String {
    format!("[{x:e}, {y:e}, {z:e}]")
}

fn scen_normal_impact(_seed: u64) -> String {
    // Gap 1.003 µm (no step lands on the exact touch), closing speed 0.2 m/s: contact from step 101; kn = E*·r/1 = 3e5 N/m,
    // duration π√(m*/kn) = 1.35e-5 s = 270 steps.
    let c = R + 0.5015e-6;
    format!(
        r#"{mats}
[simulation]
steps = 500
dt = 5e-8
gravity = [0.0, 0.0, 0.0]
damping = 0.0
[output]
history_every = 1
[[sphere]]
centre = {c0}
radius = {R:e}
material = "glass"
velocity = [0.1, 0.0, 0.0]
[[sphere]]
centre = {c1}
radius = {R:e}
material = "glass"
velocity = [-0.1, 0.0, 0.0]
"#,
        mats = materials(3e8, 0.5, 0.5),
        c0 = v(-c, 0.0, 0.0),
        c1 = v(c, 0.0, 0.0),
    )
}

/// Oblique impact: incidence speed and the tangent of the incidence angle (from the normal).
const OBLIQUE_VN: f64 = 0.2;
const OBLIQUE_VT: f64 = 0.1;

fn scen_oblique_impact(_seed: u64) -> String {
    format!(
        r#"{mats}
[simulation]
steps = 600
dt = 5e-8
gravity = [0.0, 0.0, 0.0]
damping = 0.0
[output]
history_every = 1
{floor}
[[sphere]]
centre = {c}
radius = {R:e}
material = "glass"
velocity = {vel}
"#,
        mats = materials(3e8, 0.5, 0.3),
        floor = floor_wall(),
        c = v(0.0, 0.0, R + 0.5e-6),
        vel = v(OBLIQUE_VT, 0.0, -OBLIQUE_VN),
    )
}

fn scen_slide_roll(_seed: u64) -> String {
    // Resting on the floor at its equilibrium overlap δ = m·g/kn, launched at 0.1 m/s without
    // spin: slides (Ft = μ·m·g) until v = ω·r at t = 2·v0/(7·μ·g) = 9.7 ms, then rolls.
    let e = 1e7;
    let kn = e * R;
    let delta = sphere_mass(R) * 9.81 / kn;
    format!(
        r#"{mats}
[simulation]
steps = 15000
dt = 1e-6
gravity = [0.0, 0.0, -9.81]
damping = 0.0
[output]
history_every = 10
{floor}
[[sphere]]
centre = {c}
radius = {R:e}
material = "glass"
velocity = [0.1, 0.0, 0.0]
"#,
        mats = materials(e, 0.5, 0.3),
        floor = floor_wall(),
        c = v(0.0, 0.0, R - delta),
    )
}

fn scen_settle(_seed: u64) -> String {
    format!(
        r#"{mats}
[simulation]
steps = 12000
dt = 1e-6
gravity = [0.0, 0.0, -9.81]
damping = 0.7
[output]
history_every = 5
{floor}
[[sphere]]
centre = {c}
radius = {R:e}
material = "glass"
"#,
        mats = materials(1e7, 0.5, 0.3),
        floor = floor_wall(),
        c = v(0.0, 0.0, R + 10e-6),
    )
}

/// Member centres of the case-4 clump in its own frame: a 1.6 × 1.4 mm rectangle of r = 1 mm
/// spheres. Edge neighbours overlap, diagonal ones do not, so no point lies in three members and
/// our union mass properties are exact to round-off (closed-form lenses); the D2h symmetry makes
/// the union's centre and principal axes those of YADE's sum of members, so YADE's clump frame is
/// ours up to a relabelling of the axes, and our exact mass and inertia can be imposed on it.
pub const CLUMP_MEMBERS: [[f64; 2]; 4] = [
    [0.8e-3, 0.7e-3],
    [-0.8e-3, 0.7e-3],
    [-0.8e-3, -0.7e-3],
    [0.8e-3, -0.7e-3],
];

fn scen_clump_drop(_seed: u64) -> String {
    let axis = nalgebra::Unit::new_normalize(Vec3::new(1.0, 2.0, 0.5));
    let q = Quat::from_axis_angle(&axis, 0.5);
    let local: Vec<Vec3> = CLUMP_MEMBERS
        .iter()
        .map(|m| q.transform_vector(&Vec3::new(m[0], m[1], 0.0)))
        .collect();
    let low = local.iter().map(|p| p.z).fold(f64::INFINITY, f64::min);
    let centre = Vec3::new(0.0, 0.0, R + 20e-6 - low);
    let members: Vec<String> = local
        .iter()
        .map(|p| {
            let c = centre + p;
            format!("[{:e}, {:e}, {:e}, {R:e}]", c.x, c.y, c.z)
        })
        .collect();
    format!(
        r#"{mats}
[simulation]
steps = 30000
dt = 1e-6
gravity = [0.0, 0.0, -9.81]
damping = 0.7
rotation_scheme = "yade"
[output]
history_every = 10
{floor}
[[clump]]
material = "glass"
spheres = [{members}]
velocity = [0.01, 0.0, -0.02]
omega = [3.0, -2.0, 1.0]
"#,
        mats = materials(1e7, 0.5, 0.4),
        floor = floor_wall(),
        members = members.join(", "),
    )
}

/// Members `[x, y, z, r]` (m) of the case-5 clumps in their building frame. Clump A: three
/// spheres of different radii, bent (no symmetry at all: its union centre, and its principal axes,
/// are not those of the sum of its members); members 0–1 and 0–2 overlap, 1–2 do not, so no point
/// lies in three members and our union mass properties are exact to round-off (closed-form
/// lenses). Clump B: two unequal overlapping spheres (axisymmetric, centre off the sum-of-members
/// centre).
pub const COLLISION_A: [[f64; 4]; 3] = [
    [0.0, 0.0, 0.0, 1.0e-3],
    [1.3e-3, 0.0, 0.0, 0.8e-3],
    [-0.4e-3, 1.1e-3, 0.3e-3, 0.6e-3],
];
pub const COLLISION_B: [[f64; 4]; 2] = [[0.0, 0.0, 0.0, 0.9e-3], [0.0, 0.0, 0.0, 0.6e-3]];

/// Case 5: clump A at the origin, clump B placed so that its big sphere is 20 µm from A's sphere 1
/// along a direction off the line of the approach velocities (oblique, with friction); both spin.
fn scen_clump_collision(_seed: u64) -> String {
    let a1 = Vec3::new(COLLISION_A[1][0], COLLISION_A[1][1], COLLISION_A[1][2]);
    let n = Vec3::new(1.0, 0.3, 0.15).normalize();
    let b0 = a1 + n * (COLLISION_A[1][3] + COLLISION_B[0][3] + 20e-6);
    let b1 = b0 + Vec3::new(0.6, -0.7, 0.3).normalize() * 1.0e-3;
    let sph = |c: Vec3, r: f64| format!("[{:e}, {:e}, {:e}, {r:e}]", c.x, c.y, c.z);
    let a: Vec<String> = COLLISION_A
        .iter()
        .map(|m| sph(Vec3::new(m[0], m[1], m[2]), m[3]))
        .collect();
    format!(
        r#"{mats}
[simulation]
steps = 6000
dt = 2e-7
gravity = [0.0, 0.0, 0.0]
damping = 0.0
rotation_scheme = "yade"
[output]
history_every = 5
[[clump]]
material = "glass"
spheres = [{a}]
velocity = [0.05, 0.0, 0.01]
omega = [20.0, -30.0, 40.0]
[[clump]]
material = "glass"
spheres = [{b0}, {b1}]
velocity = [-0.05, 0.01, 0.0]
omega = [-15.0, 25.0, 10.0]
"#,
        mats = materials(1e7, 0.5, 0.5),
        a = a.join(", "),
        b0 = sph(b0, COLLISION_B[0][3]),
        b1 = sph(b1, COLLISION_B[1][3]),
    )
}

/// Side of the deposition box and the height of the generation region, m.
pub const BOX_SIDE: f64 = 8e-3;
pub const BOX_FILL: f64 = 16e-3;

fn scen_deposit(seed: u64) -> String {
    let s = BOX_SIDE;
    let mut walls = String::new();
    for (name, p, n) in [
        ("bottom", [0.0, 0.0, 0.0], [0.0, 0.0, 1.0]),
        ("xmin", [0.0, 0.0, 0.0], [1.0, 0.0, 0.0]),
        ("xmax", [s, 0.0, 0.0], [-1.0, 0.0, 0.0]),
        ("ymin", [0.0, 0.0, 0.0], [0.0, 1.0, 0.0]),
        ("ymax", [0.0, s, 0.0], [0.0, -1.0, 0.0]),
    ] {
        walls += &format!(
            "[[wall]]\nname = \"{name}\"\nmaterial = \"plate\"\nshape = {{ kind = \"plane\", point = {}, normal = {} }}\n",
            v(p[0], p[1], p[2]),
            v(n[0], n[1], n[2])
        );
    }
    format!(
        r#"{mats}
[simulation]
steps = 60000
dt = 5e-6
gravity = [0.0, 0.0, -9.81]
damping = 0.3
seed = {seed}
[output]
history_every = 200
{walls}
[[generate]]
kind = "random_spheres"
count = 500
radius_min = 0.45e-3
radius_max = 0.55e-3
material = "glass"
region = {{ min = [0.0, 0.0, 0.0], max = {top} }}
"#,
        mats = materials(2e6, 0.5, 0.0),
        top = v(s, s, BOX_FILL),
    )
}

/// Side of the case-7 box and the height of its generation region, m.
pub const CLUMP_BOX_SIDE: f64 = 8e-3;
pub const CLUMP_BOX_FILL: f64 = 24e-3;

/// The case-7 clump templates (`[x, y, z, r]`, m) and how many of each: a bent three-sphere
/// grain with three radii, an unequal dumbbell and a non-planar four-sphere zigzag (placed first,
/// the largest). Only
/// neighbours overlap (no point lies in three members), so our union mass properties are exact
/// to round-off; none has the symmetry that would make YADE's sum-of-members frame the union's.
pub const CLUMP_TEMPLATES: [(&[[f64; 4]], usize); 3] = [
    (
        &[
            [0.0, 0.0, 0.0, 0.4e-3],
            [0.55e-3, 0.0, 0.0, 0.4e-3],
            [0.85e-3, 0.45e-3, 0.0, 0.35e-3],
            [0.85e-3, 0.7e-3, 0.4e-3, 0.3e-3],
        ],
        40,
    ),
    (
        &[
            [0.0, 0.0, 0.0, 0.5e-3],
            [0.65e-3, 0.0, 0.0, 0.4e-3],
            [-0.25e-3, 0.6e-3, 0.15e-3, 0.35e-3],
        ],
        60,
    ),
    (&[[0.0, 0.0, 0.0, 0.45e-3], [0.5e-3, 0.0, 0.0, 0.35e-3]], 50),
];

/// Case 7: 150 clumps of [`CLUMP_TEMPLATES`] rained into an 8 × 8 mm box (frictionless walls, as
/// case 6).
fn scen_clump_deposit(seed: u64) -> String {
    let s = CLUMP_BOX_SIDE;
    let mut walls = String::new();
    for (name, p, n) in [
        ("bottom", [0.0, 0.0, 0.0], [0.0, 0.0, 1.0]),
        ("xmin", [0.0, 0.0, 0.0], [1.0, 0.0, 0.0]),
        ("xmax", [s, 0.0, 0.0], [-1.0, 0.0, 0.0]),
        ("ymin", [0.0, 0.0, 0.0], [0.0, 1.0, 0.0]),
        ("ymax", [0.0, s, 0.0], [0.0, -1.0, 0.0]),
    ] {
        walls += &format!(
            "[[wall]]\nname = \"{name}\"\nmaterial = \"plate\"\nshape = {{ kind = \"plane\", point = {}, normal = {} }}\n",
            v(p[0], p[1], p[2]),
            v(n[0], n[1], n[2])
        );
    }
    let mut gen = String::new();
    for (members, count) in CLUMP_TEMPLATES {
        let m: Vec<String> = members
            .iter()
            .map(|m| format!("[{:e}, {:e}, {:e}, {:e}]", m[0], m[1], m[2], m[3]))
            .collect();
        gen += &format!(
            "[[generate]]\nkind = \"random_clumps\"\ncount = {count}\ntemplate = [{}]\nmaterial = \"glass\"\nregion = {{ min = [0.0, 0.0, 0.0], max = {} }}\n",
            m.join(", "),
            v(s, s, CLUMP_BOX_FILL)
        );
    }
    format!(
        r#"{mats}
[simulation]
steps = 50000
dt = 5e-6
gravity = [0.0, 0.0, -9.81]
damping = 0.3
seed = {seed}
rotation_scheme = "yade"
[output]
history_every = 500
{walls}
{gen}"#,
        mats = materials(2e6, 0.5, 0.0),
    )
}

/// Speed at which the last sphere of the case-8 fibre is pulled, m/s.
pub const FIBRE_PULL_SPEED: f64 = 1e-3;

/// Case 8: one fibre of 7 spheres (0.5 mm, 1 × 1 × 4 mm, along z), Table 1 bond law with the bond
/// alone between neighbours, no gravity, no damping (with local damping 0.7 the sign switches of
/// the damping of the nearly unaccelerated free spheres amplify round-off to 8e-4 in the force,
/// see `reference/README.md`); the pull is set by [`setup_fibre_tension`].
fn scen_fibre_tension(_seed: u64) -> String {
    r#"[simulation]
steps = 20000
dt = 2e-6
gravity = [0.0, 0.0, 0.0]
damping = 0.0
[output]
history_every = 20
[bond]
kn_bar = 9e8
ks_bar = 9e8
linear_part = "none"
[[fibre]]
material = "rubber"
centre = [0.0, 0.0, 0.0]
direction = [0.0, 0.0, 1.0]
length = "4 mm"
width = "1 mm"
"#
    .to_string()
}

/// Tip force of the case-8b cantilever, N (z, across the fibre).
pub const FIBRE_TIP_FORCE: f64 = 1e-5;

/// Case 8b: the case-8 fibre along x, damping 0.7; clamp and tip load by [`setup_fibre_cantilever`].
fn scen_fibre_cantilever(_seed: u64) -> String {
    r#"[simulation]
steps = 30000
dt = 2e-6
gravity = [0.0, 0.0, 0.0]
damping = 0.7
[output]
history_every = 20
[bond]
kn_bar = 9e8
ks_bar = 9e8
linear_part = "none"
[[fibre]]
material = "rubber"
centre = [0.0, 0.0, 0.0]
direction = [1.0, 0.0, 0.0]
length = "4 mm"
width = "1 mm"
"#
    .to_string()
}

/// First sphere clamped, constant force [`FIBRE_TIP_FORCE`] along z on the last.
fn setup_fibre_cantilever(w: &mut World) {
    let last = w.state.bodies.len() - 1;
    w.state.bodies.blocked[0] = dof::ALL;
    w.external.push((
        last as u32,
        Vec3::new(0.0, 0.0, FIBRE_TIP_FORCE),
        Vec3::zeros(),
    ));
}

/// Twisting moment on the last sphere of the case-8c fibre about the fibre axis (z), N·m.
pub const FIBRE_TWIST_MOMENT: f64 = 5e-7;

/// Case 8c: the case-8 fibre along z, no gravity, no damping (as case 8: a round-off comparison);
/// the clamp and the moment by [`setup_fibre_twist`].
fn scen_fibre_twist(_seed: u64) -> String {
    scen_fibre_tension(0)
}

/// First sphere clamped, constant moment [`FIBRE_TWIST_MOMENT`] about the fibre axis on the last,
/// every sphere at rest: the bonds twist, nothing else is loaded. (A prescribed twist, the last
/// sphere blocked and spinning from step 0, is not used: YADE's incremental moment law adds the
/// relative rotation `ω(−½)·dt` of the step before the bond existed, see `reference/README.md`.)
fn setup_fibre_twist(w: &mut World) {
    let last = w.state.bodies.len() - 1;
    w.state.bodies.blocked[0] = dof::ALL;
    w.external.push((
        last as u32,
        Vec3::zeros(),
        Vec3::new(0.0, 0.0, FIBRE_TWIST_MOMENT),
    ));
}

fn no_setup(_w: &mut World) {}

/// First sphere fixed, last sphere blocked and moved at [`FIBRE_PULL_SPEED`] along the fibre.
fn setup_fibre_tension(w: &mut World) {
    let last = w.state.bodies.len() - 1;
    w.state.bodies.blocked[0] = dof::ALL;
    w.state.bodies.blocked[last] = dof::ALL;
    w.state.bodies.vel[last] = Vec3::new(0.0, 0.0, FIBRE_PULL_SPEED);
    w.state.update_all_members();
}

fn col(name: &str, label: &str, probe: Probe) -> Column {
    Column::new(name, label, probe)
}

const SPREAD: &str = "chaotic: statistical, tolerance = spread over seeds";
const ROUND_OFF: &str = "same law, integrator and step: round-off only";
const LIGGGHTS_SLIDE: &str =
    "round-off (LIGGGHTS keeps the shear displacement, we the shear force); \
the start velocities make up for LIGGGHTS' set-up step, which leaves the shear history alone \
(else 2.5e-2 in wall_fx_N, 5e-5 in the spin)";
const SYNC: &str =
    "full-step value v(n−½) + ½dt·a(n) (YADE: rebuilt from the step's forces): round-off only";
const CLUMP_ROUND_OFF: &str = "same law, YADE's aspherical leapfrog, our exact mass and inertia: \
round-off (quaternion arithmetic in another order), amplified at each of the 7 impacts";
const FIBRE_TENSION: &str = "YADE CohFrictPhys (kn = k̄n·A', unp = initial penetration, k/k+2 \
contacts not cohesive), YADE's total normal form against our incremental bond: the same in a \
straight pull, round-off accumulated over 20000 steps";
const FIBRE_CANTILEVER: &str = "same bond law (YADE: incremental moment law); differences grow \
from round-off during the damped transient (sign switches of local damping 0.7); at rest the \
codes agree to 1e-7 except the second-order tip_ux_m (7e-4): see reference/README.md";
const FIBRE_TWIST: &str = "YADE CohFrictPhys ktw = k̄s·J with the incremental moment law, ours \
incremental: the same law about a fixed axis, round-off accumulated over 20000 steps";
const LIGGGHTS_DIGITS: &str =
    "velocity Verlet = leapfrog; LIGGGHTS prints 15 significant digits: round-off only";

const CLUMP_COLLISION: &str = "same law, YADE's aspherical leapfrog, our exact mass and inertia \
on a clump frame steered onto ours: round-off (quaternion arithmetic in another order, ≤ 1.5e-12); \
our fincham scheme would differ by up to 3.2e-6";

/// History columns of case 5, in the order [`clump_collision_columns`] builds them.
const CLUMP_COLLISION_COLUMNS: [&str; 25] = [
    "a_ux_m",
    "a_uy_m",
    "a_uz_m",
    "a_rot_w",
    "a_rot_x",
    "a_rot_y",
    "a_rot_z",
    "a_wx_radps",
    "a_wy_radps",
    "a_wz_radps",
    "b_ux_m",
    "b_uy_m",
    "b_uz_m",
    "b_rot_w",
    "b_rot_x",
    "b_rot_y",
    "b_rot_z",
    "b_wx_radps",
    "b_wy_radps",
    "b_wz_radps",
    "fn_N",
    "fa_x_N",
    "fa_y_N",
    "fa_z_N",
    "contacts",
];

/// Case 5 columns: per clump (A = body 0, B = body 1) the centre displacement, the rotation since
/// the start, the angular velocity; the normal force of the member contact A1–B0 (spheres 1, 3);
/// the contact force on A (no gravity, no walls: all of it comes from B); the number of member
/// contacts.
fn clump_collision_columns() -> Vec<Column> {
    use Axis::*;
    let xyz = [(X, "x"), (Y, "y"), (Z, "z")];
    let mut probes = Vec::new();
    for (body, tag) in [(0, "A"), (1, "B")] {
        for (axis, n) in xyz {
            probes.push((
                format!("clump {tag} displacement {n} [m]"),
                Probe::Disp { body, axis },
            ));
        }
        for (comp, n) in [
            (QComp::W, "w"),
            (QComp::X, "x"),
            (QComp::Y, "y"),
            (QComp::Z, "z"),
        ] {
            probes.push((
                format!("clump {tag} rotation since start, {n}"),
                Probe::Rot { body, comp },
            ));
        }
        for (axis, n) in xyz {
            probes.push((
                format!("clump {tag} ω_{n} (half step) [rad/s]"),
                Probe::Omega { body, axis },
            ));
        }
    }
    probes.push((
        "normal force A1–B0 [N]".into(),
        Probe::ContactFn { a: 1, b: 3 },
    ));
    for (axis, n) in xyz {
        probes.push((
            format!("contact force on A, {n} [N]"),
            Probe::BodyForce { body: 0, axis },
        ));
    }
    probes.push(("member contacts between A and B".into(), Probe::Contacts));
    CLUMP_COLLISION_COLUMNS
        .iter()
        .zip(probes)
        .map(|(name, (label, probe))| col(name, &label, probe))
        .collect()
}

/// Every case, in order.
pub fn all() -> Vec<Case> {
    use Axis::*;
    let disp = |name: &str, label: &str, body, axis| col(name, label, Probe::Disp { body, axis });
    vec![
        Case {
            id: "normal_impact",
            number: "1",
            title: "Two-sphere normal impact",
            about: "Two equal glass spheres (r = 1 mm, 2650 kg/m³) approach head-on at ±0.1 m/s \
                    from a 1 µm gap, no gravity, no damping; kn = E*·r = 3e5 N/m (rule \"yade\"), \
                    dt = 5e-8 s (270 steps in contact). Normal force, overlap, displacements and \
                    velocity over the whole contact.",
            kind: Kind::Deterministic,
            quick: true,
            vtk_every: 20,
            scenario: scen_normal_impact,
            setup: no_setup,
            prepared: None,
            columns: vec![
                col("fn_N", "normal force [N]", Probe::ContactFn { a: 0, b: 1 }),
                col(
                    "overlap_m",
                    "overlap [m]",
                    Probe::ContactOverlap { a: 0, b: 1 },
                ),
                disp("s0_ux_m", "displacement of sphere 0 [m]", 0, X),
                disp("s1_ux_m", "displacement of sphere 1 [m]", 1, X),
                col(
                    "s0_vx_mps",
                    "velocity of sphere 0 (half step) [m/s]",
                    Probe::Vel { body: 0, axis: X },
                ),
                col(
                    "s0_vx_sync_mps",
                    "velocity of sphere 0 (full step) [m/s]",
                    Probe::VelSync { body: 0, axis: X },
                ),
            ],
            references: vec![
                Reference {
                    code: Code::Yade,
                    script: "normal_impact.py",
                    checks: vec![
                        Check {
                            column: "fn_N",
                            tolerance: 1e-6,
                            note: ROUND_OFF,
                        },
                        Check {
                            column: "overlap_m",
                            tolerance: 1e-6,
                            note: ROUND_OFF,
                        },
                        Check {
                            column: "s0_ux_m",
                            tolerance: 1e-6,
                            note: ROUND_OFF,
                        },
                        Check {
                            column: "s1_ux_m",
                            tolerance: 1e-6,
                            note: ROUND_OFF,
                        },
                        Check {
                            column: "s0_vx_mps",
                            tolerance: 1e-6,
                            note: ROUND_OFF,
                        },
                        Check {
                            column: "s0_vx_sync_mps",
                            tolerance: 1e-6,
                            note: SYNC,
                        },
                    ],
                },
                Reference {
                    code: Code::Liggghts,
                    script: "normal_impact.in",
                    checks: vec![
                        Check {
                            column: "fn_N",
                            tolerance: 1e-6,
                            note: LIGGGHTS_DIGITS,
                        },
                        Check {
                            column: "overlap_m",
                            tolerance: 1e-6,
                            note: LIGGGHTS_DIGITS,
                        },
                        Check {
                            column: "s0_ux_m",
                            tolerance: 1e-6,
                            note: LIGGGHTS_DIGITS,
                        },
                        Check {
                            column: "s1_ux_m",
                            tolerance: 1e-6,
                            note: LIGGGHTS_DIGITS,
                        },
                        Check {
                            column: "s0_vx_sync_mps",
                            tolerance: 1e-6,
                            note: LIGGGHTS_DIGITS,
                        },
                    ],
                },
            ],
        },
        Case {
            id: "oblique_impact",
            number: "2a",
            title: "Oblique impact on a plane with friction",
            about: "A glass sphere (r = 1 mm) hits the floor at 0.2 m/s normal and 0.1 m/s \
                    tangential speed (tan θ = 0.5), no spin, no gravity, no damping; \
                    kn = 3e5 N/m, ks = kn/1.25, μ = 0.3. The contact slides (|Ft| = μ·Fn) for its \
                    first 75 steps while the spin builds up, sticks (the tangential spring holds \
                    the contact point, the force reverses) from step 126, and slides backwards \
                    from step 356 as Fn falls; the sphere leaves spinning. Normal and tangential \
                    force, spin, velocities, displacements.",
            kind: Kind::Deterministic,
            quick: true,
            vtk_every: 20,
            scenario: scen_oblique_impact,
            setup: no_setup,
            prepared: None,
            columns: vec![
                col(
                    "wall_fz_N",
                    "normal force on the floor [N]",
                    Probe::WallForce { wall: 0, axis: Z },
                ),
                col(
                    "wall_fx_N",
                    "tangential force on the floor [N]",
                    Probe::WallForce { wall: 0, axis: X },
                ),
                col(
                    "wy_radps",
                    "spin ω_y (half step) [rad/s]",
                    Probe::Omega { body: 0, axis: Y },
                ),
                col(
                    "vx_mps",
                    "velocity v_x (half step) [m/s]",
                    Probe::Vel { body: 0, axis: X },
                ),
                col(
                    "vz_mps",
                    "velocity v_z (half step) [m/s]",
                    Probe::Vel { body: 0, axis: Z },
                ),
                col(
                    "wy_sync_radps",
                    "spin ω_y (full step) [rad/s]",
                    Probe::OmegaSync { body: 0, axis: Y },
                ),
                col(
                    "vx_sync_mps",
                    "velocity v_x (full step) [m/s]",
                    Probe::VelSync { body: 0, axis: X },
                ),
                disp("ux_m", "displacement x [m]", 0, X),
                disp("uz_m", "displacement z [m]", 0, Z),
            ],
            references: vec![
                Reference {
                    code: Code::Yade,
                    script: "oblique_impact.py",
                    checks: vec![
                        Check {
                            column: "wall_fz_N",
                            tolerance: 1e-6,
                            note: ROUND_OFF,
                        },
                        Check {
                            column: "wall_fx_N",
                            tolerance: 1e-6,
                            note: ROUND_OFF,
                        },
                        Check {
                            column: "wy_radps",
                            tolerance: 1e-6,
                            note: ROUND_OFF,
                        },
                        Check {
                            column: "vx_mps",
                            tolerance: 1e-6,
                            note: ROUND_OFF,
                        },
                        Check {
                            column: "vz_mps",
                            tolerance: 1e-6,
                            note: ROUND_OFF,
                        },
                        Check {
                            column: "ux_m",
                            tolerance: 1e-6,
                            note: ROUND_OFF,
                        },
                        Check {
                            column: "uz_m",
                            tolerance: 1e-6,
                            note: ROUND_OFF,
                        },
                        Check {
                            column: "wy_sync_radps",
                            tolerance: 1e-6,
                            note: SYNC,
                        },
                        Check {
                            column: "vx_sync_mps",
                            tolerance: 1e-6,
                            note: SYNC,
                        },
                    ],
                },
                Reference {
                    code: Code::Liggghts,
                    script: "oblique_impact.in",
                    checks: vec![
                        Check {
                            column: "wall_fz_N",
                            tolerance: 1e-6,
                            note: LIGGGHTS_DIGITS,
                        },
                        Check {
                            column: "wall_fx_N",
                            tolerance: 1e-6,
                            note: LIGGGHTS_DIGITS,
                        },
                        Check {
                            column: "wy_sync_radps",
                            tolerance: 1e-6,
                            note: LIGGGHTS_DIGITS,
                        },
                        Check {
                            column: "vx_sync_mps",
                            tolerance: 1e-6,
                            note: LIGGGHTS_DIGITS,
                        },
                        Check {
                            column: "ux_m",
                            tolerance: 1e-6,
                            note: LIGGGHTS_DIGITS,
                        },
                        Check {
                            column: "uz_m",
                            tolerance: 1e-6,
                            note: LIGGGHTS_DIGITS,
                        },
                    ],
                },
            ],
        },
        Case {
            id: "slide_roll",
            number: "2b",
            title: "Sliding into rolling on a plane",
            about: "A glass sphere (r = 1 mm) resting on the floor at its equilibrium overlap is \
                    launched at 0.1 m/s without spin, gravity on, no damping; kn = E*·r = 1e4 N/m, \
                    μ = 0.3. It slides with Ft = μ·m·g while the spin grows, until v = ω·r at \
                    t = 2v0/(7μg) = 9.7 ms, then rolls with the tangential spring ringing: \
                    friction force, spin, velocity over 15 ms.",
            kind: Kind::Deterministic,
            quick: true,
            vtk_every: 1000,
            scenario: scen_slide_roll,
            setup: no_setup,
            prepared: None,
            columns: vec![
                col(
                    "wall_fx_N",
                    "tangential force on the floor [N]",
                    Probe::WallForce { wall: 0, axis: X },
                ),
                col(
                    "wall_fz_N",
                    "normal force on the floor [N]",
                    Probe::WallForce { wall: 0, axis: Z },
                ),
                col(
                    "wy_radps",
                    "spin ω_y (half step) [rad/s]",
                    Probe::Omega { body: 0, axis: Y },
                ),
                col(
                    "vx_mps",
                    "velocity v_x (half step) [m/s]",
                    Probe::Vel { body: 0, axis: X },
                ),
                disp("ux_m", "displacement x [m]", 0, X),
                col(
                    "wy_sync_radps",
                    "spin ω_y (full step) [rad/s]",
                    Probe::OmegaSync { body: 0, axis: Y },
                ),
                col(
                    "vx_sync_mps",
                    "velocity v_x (full step) [m/s]",
                    Probe::VelSync { body: 0, axis: X },
                ),
            ],
            references: vec![
                Reference {
                    code: Code::Yade,
                    script: "slide_roll.py",
                    checks: ["wall_fx_N", "wall_fz_N", "wy_radps", "vx_mps", "ux_m"]
                        .into_iter()
                        .map(|c| Check {
                            column: c,
                            tolerance: 1e-6,
                            note: ROUND_OFF,
                        })
                        .collect(),
                },
                Reference {
                    code: Code::Liggghts,
                    script: "slide_roll.in",
                    checks: [
                        "wall_fx_N",
                        "wall_fz_N",
                        "wy_sync_radps",
                        "vx_sync_mps",
                        "ux_m",
                    ]
                    .into_iter()
                    .map(|c| Check {
                        column: c,
                        tolerance: 1e-6,
                        note: LIGGGHTS_SLIDE,
                    })
                    .collect(),
                },
            ],
        },
        Case {
            id: "settle_damped",
            number: "3",
            title: "Sphere settling on a plane with local damping 0.7",
            about: "A glass sphere (r = 1 mm) released 10 µm above the floor, gravity 9.81 m/s², \
                    local damping 0.7 (on gravity too, as YADE's NewtonIntegrator), \
                    kn = 1e4 N/m: it falls at 0.3·g, bounces and settles; floor force, height \
                    and velocity over 12 ms until the force equals the weight.",
            kind: Kind::Deterministic,
            quick: true,
            vtk_every: 1000,
            scenario: scen_settle,
            setup: no_setup,
            prepared: None,
            columns: vec![
                col(
                    "wall_fz_N",
                    "force on the floor [N]",
                    Probe::WallForce { wall: 0, axis: Z },
                ),
                disp("uz_m", "displacement z [m]", 0, Z),
                col(
                    "vz_mps",
                    "velocity v_z (half step) [m/s]",
                    Probe::Vel { body: 0, axis: Z },
                ),
            ],
            references: vec![Reference {
                code: Code::Yade,
                script: "settle_damped.py",
                checks: vec![
                    Check {
                        column: "wall_fz_N",
                        tolerance: 1e-6,
                        note: ROUND_OFF,
                    },
                    Check {
                        column: "uz_m",
                        tolerance: 1e-6,
                        note: ROUND_OFF,
                    },
                    Check {
                        column: "vz_mps",
                        tolerance: 1e-6,
                        note: ROUND_OFF,
                    },
                ],
            }],
        },
        Case {
            id: "clump_drop",
            number: "4",
            title: "Clump dropped on a plane",
            about: "A rigid clump of four r = 1 mm spheres (a 1.6 × 1.4 mm rectangle, edge \
                    neighbours overlapping) tilted by 0.5 rad about (1, 2, 0.5), dropped from \
                    20 µm with v = (0.01, 0, −0.02) m/s and ω = (3, −2, 1) rad/s on the floor \
                    (μ = 0.4, kn = 1e4 N/m), gravity, damping 0.7, 30 ms. Exact union mass and \
                    inertia (imposed on YADE's clump), YADE's aspherical leapfrog \
                    (rotation_scheme = \"yade\"): centre displacement, rotation since the start, \
                    angular velocity and floor force.",
            kind: Kind::Deterministic,
            quick: true,
            vtk_every: 500,
            scenario: scen_clump_drop,
            setup: no_setup,
            prepared: None,
            columns: vec![
                disp("ux_m", "displacement x [m]", 0, X),
                disp("uy_m", "displacement y [m]", 0, Y),
                disp("uz_m", "displacement z [m]", 0, Z),
                col(
                    "rot_w",
                    "rotation since start, w",
                    Probe::Rot {
                        body: 0,
                        comp: QComp::W,
                    },
                ),
                col(
                    "rot_x",
                    "rotation since start, x",
                    Probe::Rot {
                        body: 0,
                        comp: QComp::X,
                    },
                ),
                col(
                    "rot_y",
                    "rotation since start, y",
                    Probe::Rot {
                        body: 0,
                        comp: QComp::Y,
                    },
                ),
                col(
                    "rot_z",
                    "rotation since start, z",
                    Probe::Rot {
                        body: 0,
                        comp: QComp::Z,
                    },
                ),
                col(
                    "wx_radps",
                    "ω_x (half step) [rad/s]",
                    Probe::Omega { body: 0, axis: X },
                ),
                col(
                    "wy_radps",
                    "ω_y (half step) [rad/s]",
                    Probe::Omega { body: 0, axis: Y },
                ),
                col(
                    "wz_radps",
                    "ω_z (half step) [rad/s]",
                    Probe::Omega { body: 0, axis: Z },
                ),
                col(
                    "wall_fx_N",
                    "force on the floor x [N]",
                    Probe::WallForce { wall: 0, axis: X },
                ),
                col(
                    "wall_fy_N",
                    "force on the floor y [N]",
                    Probe::WallForce { wall: 0, axis: Y },
                ),
                col(
                    "wall_fz_N",
                    "force on the floor z [N]",
                    Probe::WallForce { wall: 0, axis: Z },
                ),
            ],
            references: vec![Reference {
                code: Code::Yade,
                script: "clump_drop.py",
                checks: [
                    "ux_m",
                    "uy_m",
                    "uz_m",
                    "rot_w",
                    "rot_x",
                    "rot_y",
                    "rot_z",
                    "wx_radps",
                    "wy_radps",
                    "wz_radps",
                    "wall_fx_N",
                    "wall_fy_N",
                    "wall_fz_N",
                ]
                .into_iter()
                .map(|c| Check {
                    column: c,
                    tolerance: 1e-6,
                    note: CLUMP_ROUND_OFF,
                })
                .collect(),
            }],
        },
        Case {
            id: "clump_collision",
            number: "5",
            title: "Oblique collision of two spinning clumps",
            about: "Clump A (three spheres r = 1, 0.8, 0.6 mm, bent, no symmetry) and clump B \
                    (two spheres r = 0.9, 0.6 mm) approach at 0.1 m/s along x with an oblique \
                    contact normal, spinning at 54 and 31 rad/s; no gravity, no damping, μ = 0.5, \
                    E* = 1e7 Pa (kn ≈ 8.5e3 N/m), dt = 2e-7 s, 1.2 ms. Exact union mass and \
                    inertia (imposed on YADE's clumps after steering YADE's clump frame onto \
                    ours), YADE's aspherical leapfrog (rotation_scheme = \"yade\"): centre \
                    displacements, rotations since the start, angular velocities, the member \
                    contact's normal force and the contact force on A.",
            kind: Kind::Deterministic,
            quick: true,
            vtk_every: 100,
            scenario: scen_clump_collision,
            setup: no_setup,
            prepared: None,
            columns: clump_collision_columns(),
            references: vec![Reference {
                code: Code::Yade,
                script: "clump_collision.py",
                checks: CLUMP_COLLISION_COLUMNS
                    .into_iter()
                    .map(|c| Check {
                        column: c,
                        // Round-off measured ≤ 1.5e-12 (one impact, then 4700 steps of free
                        // tumbling); 1e-9 leaves three decades and stays below what the rotation
                        // scheme alone makes (fincham instead of yade: 1.1e-7–3.2e-6, checked).
                        tolerance: 1e-9,
                        note: CLUMP_COLLISION,
                    })
                    .collect(),
            }],
        },
        Case {
            id: "deposit",
            number: "6",
            title: "500 spheres deposited in a box (statistical)",
            about: "500 glass spheres (r = 0.45–0.55 mm uniform) generated at random in an \
                    8 × 8 × 16 mm region of a box with frictionless walls, μ = 0.5 between \
                    spheres, kn = E*·r̄ with E* = 2 MPa, gravity, damping 0.3, 0.3 s: both codes \
                    start from the identical state of each seed and diverge by chaos; compared \
                    are the ensemble means over the last 20 % of the run of the solid fraction \
                    (1–3 mm above the floor), the coordination number and the wall forces over \
                    the weight.",
            kind: Kind::Ensemble {
                seeds: &[1, 2, 3, 4],
                window: 0.2,
            },
            quick: false,
            vtk_every: 5000,
            scenario: scen_deposit,
            setup: no_setup,
            prepared: None,
            columns: vec![
                col(
                    "solid_fraction",
                    "solid fraction, 1–3 mm above the floor",
                    Probe::SolidFraction {
                        lo: [0.0, 0.0, 1e-3],
                        hi: [BOX_SIDE, BOX_SIDE, 3e-3],
                    },
                ),
                col("coordination", "coordination number", Probe::Coordination),
                col("contacts", "sphere–sphere contacts", Probe::Contacts),
                col(
                    "bottom_fz_N",
                    "force on the floor [N]",
                    Probe::WallForce { wall: 0, axis: Z },
                ),
                col(
                    "bottom_load",
                    "force on the floor / weight",
                    Probe::WallLoad { wall: 0, axis: Z },
                ),
                col(
                    "xmin_load",
                    "force on the xmin wall / weight",
                    Probe::WallLoad { wall: 1, axis: X },
                ),
                col(
                    "ymin_load",
                    "force on the ymin wall / weight",
                    Probe::WallLoad { wall: 3, axis: Y },
                ),
            ],
            references: vec![Reference {
                code: Code::Yade,
                script: "deposit.py",
                checks: vec![
                    Check {
                        column: "solid_fraction",
                        tolerance: 1e-3,
                        note: SPREAD,
                    },
                    Check {
                        column: "coordination",
                        tolerance: 1e-3,
                        note: SPREAD,
                    },
                    Check {
                        column: "bottom_load",
                        tolerance: 1e-3,
                        note: "→ 1 once settled (frictionless side walls); spread over seeds",
                    },
                    Check {
                        column: "xmin_load",
                        tolerance: 1e-3,
                        note: SPREAD,
                    },
                    Check {
                        column: "ymin_load",
                        tolerance: 1e-3,
                        note: SPREAD,
                    },
                ],
            }],
        },
        Case {
            id: "clump_deposit",
            number: "7",
            title: "150 clumps deposited in a box (statistical)",
            about: "150 rigid clumps (40 four-sphere zigzags r = 0.4–0.3 mm, 60 bent three-sphere \
                    grains 0.5/0.4/0.35 mm, 50 dumbbells 0.45/0.35 mm; 440 spheres) generated at \
                    random positions and orientations in an 8 × 8 × 24 mm region of a box with \
                    frictionless walls, μ = 0.5 between spheres, E* = 2 MPa, gravity, damping 0.3, \
                    0.25 s, YADE's aspherical leapfrog (rotation_scheme = \"yade\"), our exact union \
                    mass and inertia imposed on YADE's clumps: ensemble means over the last 20 % \
                    of the solid fraction of the union of the spheres (overlaps counted once, on a \
                    0.1 mm lattice, 0.5–2.5 mm above the floor), the coordination number of the \
                    clumps and the wall forces over the weight.",
            kind: Kind::Ensemble {
                seeds: &[1, 2, 3],
                window: 0.2,
            },
            quick: false,
            vtk_every: 5000,
            scenario: scen_clump_deposit,
            setup: no_setup,
            prepared: None,
            columns: vec![
                col(
                    "union_fraction",
                    "solid fraction of the union of the spheres, 0.5–2.5 mm above the floor",
                    Probe::UnionFraction(Lattice {
                        lo: [0.0, 0.0, 0.5e-3],
                        hi: [CLUMP_BOX_SIDE, CLUMP_BOX_SIDE, 2.5e-3],
                        n: [80, 80, 20],
                    })
                ),
                col("coordination", "coordination number of the clumps", Probe::Coordination),
                col("contacts", "sphere–sphere contacts between clumps", Probe::Contacts),
                col(
                    "bottom_fz_N",
                    "force on the floor [N]",
                    Probe::WallForce { wall: 0, axis: Z },
                ),
                col(
                    "bottom_load",
                    "force on the floor / weight",
                    Probe::WallLoad { wall: 0, axis: Z },
                ),
                col(
                    "xmin_load",
                    "force on the xmin wall / weight",
                    Probe::WallLoad { wall: 1, axis: X },
                ),
                col(
                    "ymin_load",
                    "force on the ymin wall / weight",
                    Probe::WallLoad { wall: 3, axis: Y },
                ),
            ],
            references: vec![Reference {
                code: Code::Yade,
                script: "clump_deposit.py",
                // Ensemble tolerance = max(1e-3, spread over the seeds of either code), as case 6;
                // the spreads measured (8.8e-3 to 3.7e-1) are far above the 1e-3 floor.
                checks: vec![
                    Check {
                        column: "union_fraction",
                        tolerance: 1e-3,
                        note: SPREAD,
                    },
                    Check {
                        column: "coordination",
                        tolerance: 1e-3,
                        note: SPREAD,
                    },
                    Check {
                        column: "bottom_load",
                        tolerance: 1e-3,
                        note: "→ 1 once settled (frictionless side walls); spread over seeds",
                    },
                    Check {
                        column: "xmin_load",
                        tolerance: 1e-3,
                        note: SPREAD,
                    },
                    Check {
                        column: "ymin_load",
                        tolerance: 1e-3,
                        note: SPREAD,
                    },
                ],
            }],
        },
        Case {
            id: "fibre_tension",
            number: "8",
            title: "Bonded fibre in tension",
            about: "One rubber fibre of 7 spheres (r = 0.5 mm, 1 × 1 × 4 mm along z) joined by 6 \
                    linear parallel bonds (k̄n = k̄s = 9e8 N/m³: kn = k̄n·A' = 706.9 N/m, \
                    linear_part = \"none\": the bond alone between neighbours), no gravity, \
                    no damping, dt = 2e-6 s. Sphere 0 fixed, sphere 6 blocked and pulled at \
                    1 mm/s along the fibre for 40 ms (1 % strain): force on the pulled and the \
                    fixed sphere (→ kn/6 = 117.8 N/m times the elongation) and the displacement \
                    of the pulled and the middle sphere.",
            kind: Kind::Deterministic,
            quick: true,
            vtk_every: 1000,
            scenario: scen_fibre_tension,
            setup: setup_fibre_tension,
            prepared: None,
            columns: vec![
                col(
                    "tip_fz_N",
                    "force on the pulled sphere z [N]",
                    Probe::BodyForce { body: 6, axis: Z },
                ),
                col(
                    "base_fz_N",
                    "force on the fixed sphere z [N]",
                    Probe::BodyForce { body: 0, axis: Z },
                ),
                disp("tip_uz_m", "displacement of the pulled sphere z [m]", 6, Z),
                disp("mid_uz_m", "displacement of the middle sphere z [m]", 3, Z),
                col(
                    "mid_vz_mps",
                    "velocity of the middle sphere z (half step) [m/s]",
                    Probe::Vel { body: 3, axis: Z },
                ),
            ],
            references: vec![Reference {
                code: Code::Yade,
                script: "fibre_tension.py",
                checks: [
                    "tip_fz_N",
                    "base_fz_N",
                    "tip_uz_m",
                    "mid_uz_m",
                    "mid_vz_mps",
                ]
                .into_iter()
                .map(|c| Check {
                    column: c,
                    tolerance: 1e-6,
                    note: FIBRE_TENSION,
                })
                .collect(),
            }],
        },
        Case {
            id: "fibre_cantilever",
            number: "8b",
            title: "Bonded fibre as a cantilever under a tip force",
            about: "The case-8 fibre (7 spheres r = 0.5 mm, 6 parallel bonds k̄n = k̄s = 9e8 N/m³, \
                    linear_part = \"none\") along x, no gravity, damping 0.7, dt = 2e-6 s: sphere 0 \
                    clamped, a constant force of 1e-5 N along z on sphere 6 (World.external; YADE \
                    O.forces.setPermF): tip deflection, rotation and axial displacement over 60 ms \
                    as the damped fibre bends to rest (static chain of bending and shear springs: 4.13e-6 m).",
            kind: Kind::Deterministic,
            quick: true,
            vtk_every: 1000,
            scenario: scen_fibre_cantilever,
            setup: setup_fibre_cantilever,
            prepared: None,
            columns: vec![
                disp("tip_uz_m", "tip deflection z [m]", 6, Z),
                disp("tip_ux_m", "tip displacement x [m]", 6, X),
                disp("mid_uz_m", "deflection of the middle sphere z [m]", 3, Z),
                col(
                    "tip_wy_radps",
                    "tip ω_y (half step) [rad/s]",
                    Probe::Omega { body: 6, axis: Y },
                ),
                col(
                    "base_fz_N",
                    "force on the clamped sphere z [N]",
                    Probe::BodyForce { body: 0, axis: Z },
                ),
            ],
            references: vec![Reference {
                code: Code::Yade,
                script: "fibre_cantilever.py",
                checks: [
                    ("tip_uz_m", 3e-3),
                    ("tip_ux_m", 1e-2),
                    ("mid_uz_m", 3e-3),
                    ("tip_wy_radps", 1e-1),
                    ("base_fz_N", 1e-1),
                ]
                .into_iter()
                .map(|(c, tolerance)| Check {
                    column: c,
                    tolerance,
                    note: FIBRE_CANTILEVER,
                })
                .collect(),
            }],
        },
        Case {
            id: "fibre_twist",
            number: "8c",
            title: "Bonded fibre in torsion",
            about: "The case-8 fibre (7 spheres r = 0.5 mm along z, 6 parallel bonds k̄n = k̄s = \
                    9e8 N/m³, linear_part = \"none\"), no gravity, no damping, dt = 2e-6 s: sphere \
                    0 clamped, a constant moment of 5e-7 N·m about the fibre axis on sphere 6 \
                    (World.external; YADE O.forces.setPermT), 40 ms: the undamped chain twists and \
                    rings about the static twist 6·M/ktw = 0.034 rad (ktw = k̄s·J = 8.84e-5 \
                    N·m/rad per bond). Bond moment on the clamped sphere, moment and rotation of \
                    the loaded and the middle sphere (YADE: CohFrictPhys ktw, incremental moment \
                    law).",
            kind: Kind::Deterministic,
            quick: true,
            vtk_every: 1000,
            scenario: scen_fibre_twist,
            setup: setup_fibre_twist,
            prepared: None,
            columns: vec![
                col(
                    "tip_mz_Nm",
                    "moment on the loaded sphere z (load + bond) [N·m]",
                    Probe::BodyTorque { body: 6, axis: Z },
                ),
                col(
                    "base_mz_Nm",
                    "moment on the clamped sphere z [N·m]",
                    Probe::BodyTorque { body: 0, axis: Z },
                ),
                col(
                    "tip_rot_z",
                    "rotation of the loaded sphere since start, z (sin θ/2)",
                    Probe::Rot {
                        body: 6,
                        comp: QComp::Z,
                    },
                ),
                col(
                    "mid_rot_z",
                    "rotation of the middle sphere since start, z (sin θ/2)",
                    Probe::Rot {
                        body: 3,
                        comp: QComp::Z,
                    },
                ),
                col(
                    "mid_wz_radps",
                    "spin of the middle sphere z (half step) [rad/s]",
                    Probe::Omega { body: 3, axis: Z },
                ),
                col(
                    "tip_wz_radps",
                    "spin of the loaded sphere z (half step) [rad/s]",
                    Probe::Omega { body: 6, axis: Z },
                ),
                col(
                    "mid_mx_Nm",
                    "moment on the middle sphere x [N·m] (no bending: 0)",
                    Probe::BodyTorque { body: 3, axis: X },
                ),
            ],
            references: vec![Reference {
                code: Code::Yade,
                script: "fibre_twist.py",
                checks: [
                    "tip_mz_Nm",
                    "base_mz_Nm",
                    "tip_rot_z",
                    "mid_rot_z",
                    "mid_wz_radps",
                    "tip_wz_radps",
                    "mid_mx_Nm",
                ]
                .into_iter()
                .map(|c| Check {
                    column: c,
                    // Measured 0 (moments, spins) and ≤ 1.1e-13 (rotations: quaternion products in
                    // another order); 1e-6 as case 8, far below what a start-up offset of one
                    // step (3.0e-4) or any error in ktw would make.
                    tolerance: 1e-6,
                    note: FIBRE_TWIST,
                })
                .collect(),
            }],
        },
        mini_shear(),
    ]
}

/// Why the mini-shear tolerances are what they are (reference/README.md, case 9).
const SHEAR_SPREAD: &str = "chaotic: curve of bin means, tolerance = max(floor, spread over seeds)";
const SHEAR_TAU: &str = "chaotic, tolerance = max(faceting error, spread over seeds); both codes' \
                         rings have edges at the split plane (YADE's facets; our cylinders' end \
                         circles), which carry 4–16 % of τ";
const SHEAR_RISE: &str = "chaotic: curve of bin means, tolerance = max(floor, spread over seeds); \
                          it was 0.16 before our rings had edges (YADE dilated 16–21 % more on \
                          every seed), 1.5e-2 with them";

/// Case 9: the shear stage of a mini direct shear ([`super::shear_case`]).
fn mini_shear() -> Case {
    let cfg = super::shear_case::config(1);
    let d = cfg.box_.diameter.0;
    let area = std::f64::consts::PI * 0.25 * d * d;
    // Wall indices of the shear box (scenario::shear::specimen::box_walls).
    let (lower_ring, upper_ring, upper_rim, top) = (1, 3, 4, 5);
    use Axis::{X, Z};
    Case {
        id: "mini_shear",
        number: "9",
        title: "mini direct shear (statistical)",
        about: "The shear stage of a mini direct shear: per seed, a specimen of ~490 sand grains \
                (Table 1 sand with rule \"yade\", spheres of the grains' volume, 0.8–1.2 mm) \
                prepared in two compacted layers and consolidated at σn = 100 kPa in an 8 mm \
                split cylinder (specimen ≈ 5 mm high) by our shear scenario, exported without \
                contact history; then in both codes the lower half moves at 25 mm/s to 8 % shear \
                strain while the PI servo holds the top plate at σn, gravity, local damping 0.7. \
                The rings and rim faces are facet polygons in YADE (yade_map). Compared over the \
                whole history, in 10 strain bins: τ (x force on the upper ring and rim over \
                πD²/4), the plate rise, the plate's σn and the coordination number.",
        kind: Kind::Curves {
            seeds: &[1, 2, 3],
            bins: 10,
        },
        quick: false,
        vtk_every: 2000,
        scenario: |_| String::new(),
        setup: no_setup,
        prepared: Some(super::shear_case::prepare),
        columns: vec![
            col(
                "shear_disp_m",
                "displacement of the lower half [m] (γ = u/D)",
                Probe::WallDisp {
                    wall: lower_ring,
                    axis: X,
                },
            ),
            col(
                "tau_Pa",
                "τ: x force on the upper ring and rim / (πD²/4) [Pa]",
                Probe::WallStress(WallSum {
                    walls: vec![upper_ring, upper_rim],
                    axis: X,
                    area,
                }),
            ),
            col(
                "sigma_n_Pa",
                "σn: force on the top plate / (πD²/4) [Pa]",
                Probe::WallStress(WallSum {
                    walls: vec![top],
                    axis: Z,
                    area,
                }),
            ),
            col(
                "plate_rise_m",
                "rise of the top plate since the start of shear [m] (dilation > 0)",
                Probe::WallDisp { wall: top, axis: Z },
            ),
            col(
                "coordination",
                "coordination number of the grains",
                Probe::Coordination,
            ),
        ],
        references: vec![Reference {
            code: Code::Yade,
            script: "mini_shear.py",
            checks: vec![
                Check {
                    column: "tau_Pa",
                    // Floor: the faceting error of τ, measured at step 0 (identical positions,
                    // only the wall geometry differs) as up to 9.9e-2 of S over the seeds
                    // (reference/README.md, case 9).
                    tolerance: 0.1,
                    note: SHEAR_TAU,
                },
                Check {
                    column: "plate_rise_m",
                    // Floor under the seed spread (measured 0.18 with 3 seeds, which is what
                    // applies); 0.05 keeps the check meaningful should a reference's seeds
                    // happen to agree closely. Without ring edges ours was 0.16 off: the check
                    // fails for that model difference whenever the spread is smaller.
                    tolerance: 0.05,
                    note: SHEAR_RISE,
                },
                Check {
                    column: "sigma_n_Pa",
                    // Floor: the servo's band, 2 % of σn (the direct-shear issue's acceptance).
                    tolerance: 0.02,
                    note: "servo-held: both codes hold σn in each bin within 0.3 %",
                },
                Check {
                    column: "coordination",
                    // Floor: the seed spread of the grains' coordination, 4e-2 (measured 4.3e-2).
                    tolerance: 0.04,
                    note: SHEAR_SPREAD,
                },
            ],
        }],
    }
}

/// The case named `id`.
pub fn find(id: &str) -> Option<Case> {
    all().into_iter().find(|c| c.id == id)
}

//! Scenario files (TOML). Read, converted to SI, validated, and turned into a [`World`].
//!
//! Every error names the file, the field and what was expected; nothing here panics on input.
//! The reference of every key is in the README ("Scenario file reference").

use crate::engine::clump::{self, InertiaRule};
use crate::engine::state::{dof, BodySpec, State};
use crate::engine::wall::{Wall, WallMotion, WallShape};
use crate::engine::world::{MaterialTable, Params, World};
use crate::engine::Vec3;
use crate::physics::contact::{Normal, PairLaw, Tangential};
use crate::units::{Acceleration, Area, Density, Force, Length, Pressure, Time, Velocity};
use rand::{Rng, SeedableRng};
use serde::Deserialize;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// The shipped material file with the paper's Table 1.
pub const TABLE1: &str = include_str!("../../materials/table1.toml");

/// A scenario error: file, field path, message.
#[derive(Debug, thiserror::Error)]
#[error("{file}: {field}: {message}")]
pub struct ConfigError {
    pub file: String,
    pub field: String,
    pub message: String,
}

impl ConfigError {
    fn new(file: &str, field: impl Into<String>, message: impl Into<String>) -> Self {
        ConfigError {
            file: file.to_string(),
            field: field.into(),
            message: message.into(),
        }
    }
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    pub simulation: Simulation,
    #[serde(default)]
    pub output: Output,
    /// `"table1"` (the shipped Table 1 file), a path relative to the scenario, or `"none"`.
    #[serde(default = "default_materials")]
    pub materials: String,
    #[serde(default)]
    pub material: Vec<MaterialDef>,
    #[serde(default)]
    pub pair: Vec<PairDef>,
    #[serde(default)]
    pub wall: Vec<WallDef>,
    #[serde(default)]
    pub sphere: Vec<SphereDef>,
    #[serde(default)]
    pub clump: Vec<ClumpDef>,
    #[serde(default)]
    pub generate: Vec<GenerateDef>,
}

fn default_materials() -> String {
    "table1".into()
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Simulation {
    /// Simulated time to run (exclusive with `steps`).
    pub duration: Option<Time>,
    /// Number of steps to run (exclusive with `duration`).
    pub steps: Option<u64>,
    /// Time step; derived from the critical step when absent.
    pub dt: Option<Time>,
    /// Fraction of the critical step used when `dt` is absent.
    #[serde(default = "default_safety")]
    pub dt_safety: f64,
    #[serde(default = "default_gravity")]
    pub gravity: [Acceleration; 3],
    /// Local damping ratio (Table 1: 0.7).
    #[serde(default = "default_damping")]
    pub damping: f64,
    /// Verlet skin; default 0.2 × the smallest radius.
    pub skin: Option<Length>,
    /// Seed of the random generator used by `[[generate]]`.
    #[serde(default)]
    pub seed: u64,
    #[serde(default)]
    pub clump_inertia: InertiaRule,
}

fn default_safety() -> f64 {
    0.2
}
fn default_gravity() -> [Acceleration; 3] {
    [Acceleration(0.0), Acceleration(0.0), Acceleration(-9.81)]
}
fn default_damping() -> f64 {
    0.7
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Output {
    /// Steps between rows of `history.csv`.
    #[serde(default = "default_history_every")]
    pub history_every: u64,
    /// Steps between VTK frames (0: first and last frame only).
    #[serde(default)]
    pub vtk_every: u64,
    /// Write VTK at all.
    #[serde(default = "yes")]
    pub vtk: bool,
}

impl Default for Output {
    fn default() -> Self {
        Output {
            history_every: default_history_every(),
            vtk_every: 0,
            vtk: true,
        }
    }
}

fn default_history_every() -> u64 {
    100
}
fn yes() -> bool {
    true
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialDef {
    pub name: String,
    pub density: Density,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PairDef {
    pub materials: [String; 2],
    pub normal: Normal,
    pub tangential: Tangential,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WallDef {
    pub name: String,
    pub material: String,
    pub shape: ShapeDef,
    #[serde(default)]
    pub motion: MotionDef,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum ShapeDef {
    Plane {
        point: [Length; 3],
        normal: [f64; 3],
    },
    Cylinder {
        base: [Length; 3],
        axis: [f64; 3],
        radius: Length,
        height: Length,
    },
}

#[derive(Debug, Clone, Default, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum MotionDef {
    #[default]
    Fixed,
    Velocity {
        velocity: [Velocity; 3],
    },
    /// Servo along the wall's normal (planes) towards a target force, or a stress times `area`.
    Servo {
        target_force: Option<Force>,
        target_stress: Option<Pressure>,
        area: Option<Area>,
        /// Speed per unit force error, m/(s·N).
        gain: f64,
        max_speed: Velocity,
    },
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SphereDef {
    pub centre: [Length; 3],
    pub radius: Length,
    pub material: String,
    #[serde(default)]
    pub velocity: [Velocity; 3],
    #[serde(default)]
    pub omega: [f64; 3],
    /// Blocked degrees of freedom: any of `x y z` (translation) and `X Y Z` (rotation).
    #[serde(default)]
    pub blocked: String,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClumpDef {
    pub material: String,
    /// Member spheres `[x, y, z, r]` in metres (global coordinates).
    pub spheres: Vec<[f64; 4]>,
    #[serde(default)]
    pub velocity: [Velocity; 3],
    #[serde(default)]
    pub omega: [f64; 3],
    #[serde(default)]
    pub blocked: String,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Region {
    pub min: [Length; 3],
    pub max: [Length; 3],
}

#[derive(Debug, Clone, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum GenerateDef {
    /// `count` spheres placed at random without overlap in `region` (centres such that the whole
    /// sphere lies inside), radii uniform in `[radius_min, radius_max]`.
    RandomSpheres {
        count: usize,
        radius_min: Length,
        radius_max: Length,
        material: String,
        region: Region,
    },
    /// `count` copies of a clump template (member spheres `[x, y, z, r]` relative to any origin, in
    /// metres), at random positions and orientations without overlap of their bounding spheres.
    RandomClumps {
        count: usize,
        template: Vec<[f64; 4]>,
        material: String,
        region: Region,
    },
}

/// A scenario ready to run.
#[derive(Debug)]
pub struct Loaded {
    pub world: World,
    pub steps: u64,
    pub output: Output,
    pub seed: u64,
    /// The scenario text as read (copied into the run folder).
    pub text: String,
    /// Lines worth printing before the run (time step and its margin, counts).
    pub info: Vec<String>,
    /// Critical time step `min √(m/k)`.
    pub dt_critical: f64,
}

fn v3(a: &[Length; 3]) -> Vec3 {
    Vec3::new(a[0].0, a[1].0, a[2].0)
}
fn v3f(a: &[f64; 3]) -> Vec3 {
    Vec3::new(a[0], a[1], a[2])
}
fn v3v(a: &[Velocity; 3]) -> Vec3 {
    Vec3::new(a[0].0, a[1].0, a[2].0)
}

fn parse_blocked(file: &str, field: &str, s: &str) -> Result<u8, ConfigError> {
    let mut m = 0;
    for c in s.chars() {
        m |= match c {
            'x' => dof::X,
            'y' => dof::Y,
            'z' => dof::Z,
            'X' => dof::RX,
            'Y' => dof::RY,
            'Z' => dof::RZ,
            _ => {
                return Err(ConfigError::new(
                    file,
                    field,
                    format!("unknown degree of freedom '{c}' in \"{s}\" (expected letters from \"xyzXYZ\")"),
                ))
            }
        };
    }
    Ok(m)
}

fn unit_vector(file: &str, field: &str, a: &[f64; 3]) -> Result<Vec3, ConfigError> {
    let v = v3f(a);
    if !v.iter().all(|x| x.is_finite()) {
        return Err(ConfigError::new(file, field, "must be three finite numbers"));
    }
    let n = v.norm();
    if n < 1e-12 {
        return Err(ConfigError::new(file, field, "must be a non-zero vector"));
    }
    Ok(v / n)
}

fn finite3(file: &str, field: &str, v: Vec3) -> Result<Vec3, ConfigError> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(v)
    } else {
        Err(ConfigError::new(file, field, "must be three finite numbers"))
    }
}

/// Reads and validates a scenario file.
pub fn load(path: &Path) -> Result<Loaded, ConfigError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path)
        .map_err(|e| ConfigError::new(&file, "(file)", format!("cannot read: {e}")))?;
    let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
    from_str(&text, &file, &dir)
}

/// Parses TOML text, reporting errors against `file`; paths are relative to `dir`.
pub fn from_str(text: &str, file: &str, dir: &Path) -> Result<Loaded, ConfigError> {
    if text.trim().is_empty() {
        return Err(ConfigError::new(file, "(file)", "is empty (expected a [simulation] table at least)"));
    }
    let sc: Scenario = toml::from_str(text).map_err(|e| {
        let msg = e.message().to_string();
        let loc = e
            .span()
            .map(|s| {
                let line = text[..s.start.min(text.len())].matches('\n').count() + 1;
                format!("line {line}")
            })
            .unwrap_or_else(|| "(file)".into());
        ConfigError::new(file, loc, msg)
    })?;
    build(sc, text, file, dir)
}

fn material_table(sc: &Scenario, file: &str, dir: &Path) -> Result<MaterialTable, ConfigError> {
    #[derive(Deserialize)]
    #[serde(deny_unknown_fields)]
    struct MatFile {
        #[serde(default)]
        material: Vec<MaterialDef>,
        #[serde(default)]
        pair: Vec<PairDef>,
    }
    let mut mats: Vec<MaterialDef> = Vec::new();
    let mut pairs: Vec<(PairDef, String)> = Vec::new();
    let base_text;
    let base_name;
    match sc.materials.as_str() {
        "none" => {
            base_text = String::new();
            base_name = String::new();
        }
        "table1" => {
            base_text = TABLE1.to_string();
            base_name = "materials/table1.toml (built in)".to_string();
        }
        p => {
            let pb: PathBuf = dir.join(p);
            base_text = std::fs::read_to_string(&pb).map_err(|e| {
                ConfigError::new(file, "materials", format!("cannot read material file '{}': {e}", pb.display()))
            })?;
            base_name = pb.display().to_string();
        }
    }
    if !base_text.is_empty() {
        let mf: MatFile = toml::from_str(&base_text)
            .map_err(|e| ConfigError::new(&base_name, "(file)", e.message().to_string()))?;
        mats.extend(mf.material);
        pairs.extend(mf.pair.into_iter().map(|p| (p, base_name.clone())));
    }
    // Scenario entries override same-named materials and pairs from the material file.
    for m in &sc.material {
        mats.retain(|x| x.name != m.name);
        mats.push(m.clone());
    }
    for p in &sc.pair {
        let key = |q: &PairDef| {
            let mut k = q.materials.clone();
            k.sort();
            k
        };
        pairs.retain(|(q, src)| src == file || key(q) != key(p));
        pairs.push((p.clone(), file.to_string()));
    }
    let names: Vec<String> = mats.iter().map(|m| m.name.clone()).collect();
    for (k, m) in mats.iter().enumerate() {
        if names[..k].contains(&m.name) {
            return Err(ConfigError::new(file, format!("material '{}'", m.name), "is defined twice"));
        }
        if !(m.density.0 > 0.0) {
            return Err(ConfigError::new(
                file,
                format!("material '{}'.density", m.name),
                format!("must be > 0 kg/m3, got {}", m.density.0),
            ));
        }
    }
    let n = names.len();
    let mut laws = vec![None; n * n];
    for (k, (p, src)) in pairs.iter().enumerate() {
        let field = format!("pair[{k}] {:?}", p.materials);
        let ia = names.iter().position(|x| *x == p.materials[0]);
        let ib = names.iter().position(|x| *x == p.materials[1]);
        let (Some(a), Some(b)) = (ia, ib) else {
            return Err(ConfigError::new(
                src,
                field,
                format!("names an unknown material (known: {})", names.join(", ")),
            ));
        };
        match p.normal {
            Normal::Linear { e_star, .. } if !(e_star > 0.0) => {
                return Err(ConfigError::new(src, format!("{field}.normal.e_star"), format!("must be > 0 Pa, got {e_star}")))
            }
            Normal::LinearFixed { kn } if !(kn > 0.0) => {
                return Err(ConfigError::new(src, format!("{field}.normal.kn"), format!("must be > 0 N/m, got {kn}")))
            }
            _ => {}
        }
        let Tangential::Coulomb { kappa, mu } = p.tangential;
        if !(kappa > 0.0 && kappa.is_finite()) {
            return Err(ConfigError::new(src, format!("{field}.tangential.kappa"), format!("must be > 0 (kn/ks), got {kappa}")));
        }
        if !(mu >= 0.0 && mu.is_finite()) {
            return Err(ConfigError::new(src, format!("{field}.tangential.mu"), format!("must be ≥ 0, got {mu}")));
        }
        if laws[a * n + b].is_some() && src == file && sc.pair.iter().filter(|q| {
            let mut x = q.materials.clone();
            x.sort();
            let mut y = p.materials.clone();
            y.sort();
            x == y
        }).count() > 1 {
            return Err(ConfigError::new(src, field, "this pair of materials is defined twice"));
        }
        let law = PairLaw {
            normal: p.normal,
            tangential: p.tangential,
        };
        laws[a * n + b] = Some(law);
        laws[b * n + a] = Some(law);
    }
    Ok(MaterialTable {
        names,
        density: mats.iter().map(|m| m.density.0).collect(),
        laws,
    })
}

fn build(sc: Scenario, text: &str, file: &str, dir: &Path) -> Result<Loaded, ConfigError> {
    let materials = material_table(&sc, file, dir)?;
    let mat = |field: &str, name: &str| -> Result<u16, ConfigError> {
        materials.index(name).ok_or_else(|| {
            ConfigError::new(
                file,
                field,
                format!("unknown material '{name}' (known: {})", materials.names.join(", ")),
            )
        })
    };
    let sim = &sc.simulation;
    if !(0.0..1.0).contains(&sim.damping) {
        return Err(ConfigError::new(file, "simulation.damping", format!("must be in [0, 1), got {}", sim.damping)));
    }
    if !(sim.dt_safety > 0.0 && sim.dt_safety <= 1.0) {
        return Err(ConfigError::new(file, "simulation.dt_safety", format!("must be in (0, 1], got {}", sim.dt_safety)));
    }
    if let InertiaRule::Union { angular_nodes } = sim.clump_inertia {
        if angular_nodes < 4 {
            return Err(ConfigError::new(file, "simulation.clump_inertia.angular_nodes", format!("must be ≥ 4, got {angular_nodes}")));
        }
    }
    let gravity = finite3(file, "simulation.gravity", Vec3::new(sim.gravity[0].0, sim.gravity[1].0, sim.gravity[2].0))?;
    if sc.output.history_every == 0 {
        return Err(ConfigError::new(file, "output.history_every", "must be ≥ 1 step"));
    }

    // Walls.
    let mut walls = Vec::new();
    for (k, w) in sc.wall.iter().enumerate() {
        let f = format!("wall[{k}] '{}'", w.name);
        if sc.wall[..k].iter().any(|x| x.name == w.name) {
            return Err(ConfigError::new(file, f, "wall name used twice"));
        }
        let m = mat(&format!("{f}.material"), &w.material)?;
        let shape = match &w.shape {
            ShapeDef::Plane { point, normal } => WallShape::Plane {
                point: finite3(file, &format!("{f}.shape.point"), v3(point))?,
                normal: unit_vector(file, &format!("{f}.shape.normal"), normal)?,
            },
            ShapeDef::Cylinder { base, axis, radius, height } => {
                if !(radius.0 > 0.0) {
                    return Err(ConfigError::new(file, format!("{f}.shape.radius"), format!("must be > 0 m, got {}", radius.0)));
                }
                if !(height.0 > 0.0) {
                    return Err(ConfigError::new(file, format!("{f}.shape.height"), format!("must be > 0 m, got {}", height.0)));
                }
                WallShape::Cylinder {
                    base: finite3(file, &format!("{f}.shape.base"), v3(base))?,
                    axis: unit_vector(file, &format!("{f}.shape.axis"), axis)?,
                    radius: radius.0,
                    height: height.0,
                }
            }
        };
        let motion = match &w.motion {
            MotionDef::Fixed => WallMotion::Fixed,
            MotionDef::Velocity { velocity } => WallMotion::Velocity(v3v(velocity)),
            MotionDef::Servo { target_force, target_stress, area, gain, max_speed } => {
                let WallShape::Plane { normal, .. } = shape else {
                    return Err(ConfigError::new(file, format!("{f}.motion"), "a servo needs a plane wall"));
                };
                let target = match (target_force, target_stress, area) {
                    (Some(t), None, None) => t.0,
                    (None, Some(s), Some(a)) if a.0 > 0.0 => s.0 * a.0,
                    (None, Some(_), _) => {
                        return Err(ConfigError::new(file, format!("{f}.motion.area"), "target_stress needs area > 0 (e.g. \"3848 mm2\")"))
                    }
                    _ => {
                        return Err(ConfigError::new(
                            file,
                            format!("{f}.motion"),
                            "a servo needs exactly one of target_force, or target_stress with area",
                        ))
                    }
                };
                if !(*gain > 0.0 && gain.is_finite()) {
                    return Err(ConfigError::new(file, format!("{f}.motion.gain"), format!("must be > 0 m/(s·N), got {gain}")));
                }
                if !(max_speed.0 > 0.0) {
                    return Err(ConfigError::new(file, format!("{f}.motion.max_speed"), format!("must be > 0 m/s, got {}", max_speed.0)));
                }
                WallMotion::Servo { direction: normal, target, gain: *gain, max_speed: max_speed.0 }
            }
        };
        walls.push(Wall::new(w.name.clone(), shape, motion, m));
    }
    // Facing planes must leave room between them.
    for a in 0..walls.len() {
        for b in a + 1..walls.len() {
            if let (WallShape::Plane { point: pa, normal: na }, WallShape::Plane { point: pb, normal: nb }) =
                (&walls[a].shape, &walls[b].shape)
            {
                if na.dot(nb) < -1.0 + 1e-9 {
                    let gap = (pb - pa).dot(na);
                    if gap <= 0.0 {
                        return Err(ConfigError::new(
                            file,
                            format!("wall '{}' and wall '{}'", walls[a].name, walls[b].name),
                            format!("face each other but leave no room between them (gap {gap:e} m): check their points and normals"),
                        ));
                    }
                }
            }
        }
    }

    // Bodies.
    let mut specs: Vec<(BodySpec, String)> = Vec::new();
    for (k, s) in sc.sphere.iter().enumerate() {
        let f = format!("sphere[{k}]");
        if !(s.radius.0 > 0.0) {
            return Err(ConfigError::new(file, format!("{f}.radius"), format!("must be > 0 m, got {}", s.radius.0)));
        }
        specs.push((
            BodySpec {
                spheres: vec![(finite3(file, &format!("{f}.centre"), v3(&s.centre))?, s.radius.0)],
                material: mat(&format!("{f}.material"), &s.material)?,
                velocity: v3v(&s.velocity),
                omega: finite3(file, &format!("{f}.omega"), v3f(&s.omega))?,
                blocked: parse_blocked(file, &format!("{f}.blocked"), &s.blocked)?,
            },
            f,
        ));
    }
    for (k, c) in sc.clump.iter().enumerate() {
        let f = format!("clump[{k}]");
        let members = check_members(file, &format!("{f}.spheres"), &c.spheres)?;
        specs.push((
            BodySpec {
                spheres: members,
                material: mat(&format!("{f}.material"), &c.material)?,
                velocity: v3v(&c.velocity),
                omega: finite3(file, &format!("{f}.omega"), v3f(&c.omega))?,
                blocked: parse_blocked(file, &format!("{f}.blocked"), &c.blocked)?,
            },
            f,
        ));
    }
    let mut rng = rand_pcg::Pcg64::seed_from_u64(sim.seed);
    for (k, g) in sc.generate.iter().enumerate() {
        let f = format!("generate[{k}]");
        generate(file, &f, g, &mat, &mut rng, &mut specs)?;
    }
    if specs.is_empty() {
        return Err(ConfigError::new(file, "(bodies)", "the scenario has no [[sphere]], [[clump]] or [[generate]] entry"));
    }
    // Spheres must start in front of every plane.
    for (spec, f) in &specs {
        for (c, r) in &spec.spheres {
            for w in &walls {
                if let WallShape::Plane { point, normal } = &w.shape {
                    let d = (c - point).dot(normal);
                    if d < 0.0 {
                        return Err(ConfigError::new(
                            file,
                            f.clone(),
                            format!("a sphere (centre {:?}, r = {r:e} m) lies behind wall '{}'", [c.x, c.y, c.z], w.name),
                        ));
                    }
                }
            }
        }
    }
    // Material pairs that can meet must be defined.
    let mut used: Vec<u16> = specs.iter().map(|(s, _)| s.material).collect();
    used.sort_unstable();
    used.dedup();
    for (ia, &a) in used.iter().enumerate() {
        for &b in &used[ia..] {
            if materials.law(a, b).is_none() {
                return Err(ConfigError::new(
                    file,
                    "pair",
                    format!(
                        "no [[pair]] defines the contact between '{}' and '{}', which both occur in this scenario",
                        materials.names[a as usize], materials.names[b as usize]
                    ),
                ));
            }
        }
        for w in &walls {
            if materials.law(a, w.material).is_none() {
                return Err(ConfigError::new(
                    file,
                    "pair",
                    format!(
                        "no [[pair]] defines the contact between '{}' and the material '{}' of wall '{}'",
                        materials.names[a as usize], materials.names[w.material as usize], w.name
                    ),
                ));
            }
        }
    }

    // Build the state.
    let mut state = State::default();
    for (spec, _) in &specs {
        let rho = materials.density[spec.material as usize];
        let props = clump::mass_properties(&spec.spheres, rho, sim.clump_inertia);
        state.add_body(spec, &props);
    }
    let rmin = state.spheres.radius.iter().cloned().fold(f64::INFINITY, f64::min);
    let rmax = state.spheres.radius.iter().cloned().fold(0.0, f64::max);

    // Critical time step: min over spheres of √(m_s/k_max), m_s the mass of the sphere alone
    // (conservative for clumps) and k_max the stiffest law it can meet (other spheres, walls).
    let mut dt_crit = f64::INFINITY;
    let mut crit_what = String::new();
    for &a in &used {
        let partners: Vec<(u16, bool)> = used
            .iter()
            .map(|&m| (m, false))
            .chain(walls.iter().map(|w| (w.material, true)))
            .collect();
        for s in 0..state.spheres.len() {
            if state.spheres.material[s] != a {
                continue;
            }
            let r = state.spheres.radius[s];
            let m = materials.density[a as usize] * 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
            for &(b, is_wall) in &partners {
                let law = materials.law(a, b).expect("checked above");
                let k = if is_wall {
                    law.birth(r, None).kn
                } else {
                    [law.birth(r, Some(r)).kn, law.birth(r, Some(rmax)).kn, law.birth(r, Some(rmin)).kn]
                        .into_iter()
                        .fold(0.0, f64::max)
                };
                let dtc = (m / k).sqrt();
                if dtc < dt_crit {
                    dt_crit = dtc;
                    crit_what = format!(
                        "{}–{} contacts of the r = {:.3e} m spheres (kn = {:.3e} N/m)",
                        materials.names[a as usize], materials.names[b as usize], r, k
                    );
                }
            }
        }
    }
    let dt = match sim.dt {
        Some(t) => {
            if !(t.0 > 0.0) {
                return Err(ConfigError::new(file, "simulation.dt", format!("must be > 0 s, got {}", t.0)));
            }
            if t.0 > dt_crit {
                return Err(ConfigError::new(
                    file,
                    "simulation.dt",
                    format!(
                        "{:e} s is above the critical step √(m/k) = {:e} s set by {crit_what}; use at most {:e} s or omit dt",
                        t.0, dt_crit, 0.2 * dt_crit
                    ),
                ));
            }
            t.0
        }
        None => sim.dt_safety * dt_crit,
    };
    let steps = match (sim.duration, sim.steps) {
        (Some(d), None) if d.0 > 0.0 => (d.0 / dt).ceil() as u64,
        (None, Some(n)) if n > 0 => n,
        (Some(d), None) => return Err(ConfigError::new(file, "simulation.duration", format!("must be > 0 s, got {}", d.0))),
        (None, Some(_)) => return Err(ConfigError::new(file, "simulation.steps", "must be ≥ 1")),
        _ => {
            return Err(ConfigError::new(
                file,
                "simulation",
                "give exactly one of duration (e.g. \"0.1 s\") or steps",
            ))
        }
    };
    let skin = match sim.skin {
        Some(s) if s.0 > 0.0 && s.0.is_finite() => s.0,
        Some(s) => return Err(ConfigError::new(file, "simulation.skin", format!("must be > 0 m, got {}", s.0))),
        None => 0.2 * rmin,
    };
    let info = vec![
        format!(
            "{} bodies, {} spheres, {} walls, {} materials",
            state.bodies.len(),
            state.spheres.len(),
            walls.len(),
            materials.len()
        ),
        format!(
            "time step {dt:.4e} s = {:.3} × critical {dt_crit:.4e} s (set by {crit_what}); {steps} steps",
            dt / dt_crit
        ),
    ];
    let params = Params {
        dt,
        gravity,
        damping: sim.damping,
        skin,
    };
    Ok(Loaded {
        world: World::new(state, walls, materials, params),
        steps,
        output: sc.output.clone(),
        seed: sim.seed,
        text: text.to_string(),
        info,
        dt_critical: dt_crit,
    })
}

fn check_members(file: &str, field: &str, m: &[[f64; 4]]) -> Result<Vec<(Vec3, f64)>, ConfigError> {
    if m.is_empty() {
        return Err(ConfigError::new(file, field, "needs at least one sphere [x, y, z, r]"));
    }
    let mut out = Vec::with_capacity(m.len());
    for (k, s) in m.iter().enumerate() {
        if !s.iter().all(|x| x.is_finite()) {
            return Err(ConfigError::new(file, format!("{field}[{k}]"), "must be four finite numbers [x, y, z, r] in metres"));
        }
        if !(s[3] > 0.0) {
            return Err(ConfigError::new(file, format!("{field}[{k}]"), format!("radius must be > 0 m, got {}", s[3])));
        }
        out.push((Vec3::new(s[0], s[1], s[2]), s[3]));
    }
    Ok(out)
}

fn check_region(file: &str, field: &str, r: &Region) -> Result<(Vec3, Vec3), ConfigError> {
    let (lo, hi) = (v3(&r.min), v3(&r.max));
    for k in 0..3 {
        if !(hi[k] > lo[k]) {
            return Err(ConfigError::new(
                file,
                format!("{field}.region"),
                format!("max must exceed min on every axis (axis {k}: min {} m, max {} m)", lo[k], hi[k]),
            ));
        }
    }
    Ok((lo, hi))
}

/// Random sequential insertion without overlap, with a cell hash for the overlap test.
fn place_random<R: Rng>(
    rng: &mut R,
    lo: Vec3,
    hi: Vec3,
    radii: &[f64],
    existing: &[(Vec3, f64)],
) -> Option<Vec<Vec3>> {
    let rmax = radii.iter().cloned().fold(0.0, f64::max).max(existing.iter().map(|e| e.1).fold(0.0, f64::max));
    let cell = 2.0 * rmax.max(1e-30);
    let key = |p: &Vec3| ((p.x / cell).floor() as i64, (p.y / cell).floor() as i64, (p.z / cell).floor() as i64);
    let mut hash: HashMap<(i64, i64, i64), Vec<(Vec3, f64)>> = HashMap::new();
    for e in existing {
        hash.entry(key(&e.0)).or_default().push(*e);
    }
    let mut out = Vec::with_capacity(radii.len());
    for &r in radii {
        let mut placed = false;
        for _attempt in 0..20_000 {
            let p = Vec3::new(
                rng.gen_range(lo.x + r..=(hi.x - r).max(lo.x + r)),
                rng.gen_range(lo.y + r..=(hi.y - r).max(lo.y + r)),
                rng.gen_range(lo.z + r..=(hi.z - r).max(lo.z + r)),
            );
            let (kx, ky, kz) = key(&p);
            let mut free = true;
            'n: for dx in -1..=1 {
                for dy in -1..=1 {
                    for dz in -1..=1 {
                        if let Some(v) = hash.get(&(kx + dx, ky + dy, kz + dz)) {
                            for (q, rq) in v {
                                if (p - q).norm() < r + rq {
                                    free = false;
                                    break 'n;
                                }
                            }
                        }
                    }
                }
            }
            if free {
                hash.entry(key(&p)).or_default().push((p, r));
                out.push(p);
                placed = true;
                break;
            }
        }
        if !placed {
            return None;
        }
    }
    Some(out)
}

fn generate<R: Rng>(
    file: &str,
    f: &str,
    g: &GenerateDef,
    mat: &dyn Fn(&str, &str) -> Result<u16, ConfigError>,
    rng: &mut R,
    specs: &mut Vec<(BodySpec, String)>,
) -> Result<(), ConfigError> {
    let existing: Vec<(Vec3, f64)> = specs
        .iter()
        .map(|(s, _)| {
            // Bounding sphere of each existing body.
            let c = s.spheres.iter().fold(Vec3::zeros(), |a, (p, _)| a + p) / s.spheres.len() as f64;
            let r = s.spheres.iter().map(|(p, r)| (p - c).norm() + r).fold(0.0, f64::max);
            (c, r)
        })
        .collect();
    match g {
        GenerateDef::RandomSpheres { count, radius_min, radius_max, material, region } => {
            let m = mat(&format!("{f}.material"), material)?;
            if !(radius_min.0 > 0.0 && radius_max.0 >= radius_min.0) {
                return Err(ConfigError::new(
                    file,
                    format!("{f}.radius_min"),
                    format!("need 0 < radius_min ≤ radius_max, got {} and {} m", radius_min.0, radius_max.0),
                ));
            }
            let (lo, hi) = check_region(file, f, region)?;
            if (0..3).any(|k| hi[k] - lo[k] < 2.0 * radius_max.0) {
                return Err(ConfigError::new(file, format!("{f}.region"), "is smaller than one sphere diameter on some axis"));
            }
            let radii: Vec<f64> = (0..*count)
                .map(|_| if radius_max.0 > radius_min.0 { rng.gen_range(radius_min.0..radius_max.0) } else { radius_min.0 })
                .collect();
            let pos = place_random(rng, lo, hi, &radii, &existing).ok_or_else(|| {
                ConfigError::new(file, format!("{f}.count"), format!("{count} spheres do not fit in the region without overlap: enlarge the region or lower the count"))
            })?;
            for (p, r) in pos.into_iter().zip(radii) {
                specs.push((BodySpec { spheres: vec![(p, r)], material: m, velocity: Vec3::zeros(), omega: Vec3::zeros(), blocked: 0 }, f.to_string()));
            }
        }
        GenerateDef::RandomClumps { count, template, material, region } => {
            let m = mat(&format!("{f}.material"), material)?;
            let members = check_members(file, &format!("{f}.template"), template)?;
            let (lo, hi) = check_region(file, f, region)?;
            let c = members.iter().fold(Vec3::zeros(), |a, (p, _)| a + p) / members.len() as f64;
            let rb = members.iter().map(|(p, r)| (p - c).norm() + r).fold(0.0, f64::max);
            if (0..3).any(|k| hi[k] - lo[k] < 2.0 * rb) {
                return Err(ConfigError::new(file, format!("{f}.region"), "is smaller than one clump on some axis"));
            }
            let pos = place_random(rng, lo, hi, &vec![rb; *count], &existing).ok_or_else(|| {
                ConfigError::new(file, format!("{f}.count"), format!("{count} clumps do not fit in the region without overlap: enlarge the region or lower the count"))
            })?;
            for p in pos {
                // Uniform random orientation from a normalised 4-D Gaussian.
                let q = loop {
                    let v: [f64; 4] = [0, 1, 2, 3].map(|_| rng.gen_range(-1.0..1.0));
                    let n2: f64 = v.iter().map(|x| x * x).sum();
                    if n2 > 1e-6 && n2 <= 1.0 {
                        break nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(v[0], v[1], v[2], v[3]));
                    }
                };
                let spheres = members.iter().map(|(x, r)| (p + q.transform_vector(&(x - c)), *r)).collect();
                specs.push((BodySpec { spheres, material: m, velocity: Vec3::zeros(), omega: Vec3::zeros(), blocked: 0 }, f.to_string()));
            }
        }
    }
    Ok(())
}

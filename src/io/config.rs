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
    /// The parallel-bond law of fibres (default: Table 1, k̄n = k̄s = 9e8 N/m³, λ̄ = 1).
    #[serde(default)]
    pub bond: Option<crate::physics::bond::parallel_bond::BondParams>,
    #[serde(default)]
    pub fibre: Vec<FibreDef>,
}

/// A rubber fibre: `spheres` overlapping spheres of diameter `width` on a line of total length
/// `length` (end to end), centred on `centre` along `direction`; neighbours are bonded.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FibreDef {
    pub material: String,
    pub centre: [Length; 3],
    pub direction: [f64; 3],
    pub length: Length,
    pub width: Length,
    #[serde(default = "seven")]
    pub spheres: u32,
    #[serde(default)]
    pub velocity: [Velocity; 3],
}

fn seven() -> u32 {
    7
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
    /// Rotation scheme of clumps: "fincham" (second order) or "yade" (YADE's, first order).
    #[serde(default)]
    pub rotation_scheme: crate::engine::integrate::RotationScheme,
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

#[derive(Debug, Clone, Deserialize, serde::Serialize)]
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
    /// Rolling resistance (`{ model = "rrlinear", mu_r = 0.05 }`); none by default.
    #[serde(default)]
    pub rolling: Option<crate::physics::contact::Rolling>,
    /// Viscous contact damping (`{ model = "viscous", ratio = 0.3 }`); none by default.
    #[serde(default)]
    pub damping: Option<crate::physics::contact::Damping>,
    /// Cohesion (`{ model = "constant", stress = "20 kPa" }`); none by default.
    #[serde(default)]
    pub cohesion: Option<crate::physics::contact::Cohesion>,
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

/// `x > 0`, false for NaN: `!positive(x)` refuses zero, negative and NaN values alike.
fn positive(x: f64) -> bool {
    x > 0.0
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
                    format!(
                    "unknown degree of freedom '{c}' in \"{s}\" (expected letters from \"xyzXYZ\")"
                ),
                ))
            }
        };
    }
    Ok(m)
}

fn unit_vector(file: &str, field: &str, a: &[f64; 3]) -> Result<Vec3, ConfigError> {
    let v = v3f(a);
    if !v.iter().all(|x| x.is_finite()) {
        return Err(ConfigError::new(
            file,
            field,
            format!("must be three finite numbers, got {a:?}"),
        ));
    }
    let n = v.norm();
    if n < 1e-12 {
        return Err(ConfigError::new(
            file,
            field,
            format!("must be a non-zero vector, got {a:?}"),
        ));
    }
    Ok(v / n)
}

fn finite3(file: &str, field: &str, v: Vec3) -> Result<Vec3, ConfigError> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(v)
    } else {
        Err(ConfigError::new(
            file,
            field,
            format!("must be three finite numbers, got {:?}", [v.x, v.y, v.z]),
        ))
    }
}

/// Deserializes TOML `text` into `T`, reporting errors against `file`.
///
/// A syntax error names its line; a data error names the key path of the offending item (e.g.
/// `sphere[2].radius`, found from the error's position by [`key_path_at`]) and reads
/// "expected …, got …" with the line in parentheses.
fn parse_toml<T: serde::de::DeserializeOwned>(text: &str, file: &str) -> Result<T, ConfigError> {
    let line_of = |offset: usize| text.get(..offset).unwrap_or(text).matches('\n').count() + 1;
    if let Err(e) = text.parse::<toml::Table>() {
        let field = e
            .span()
            .map(|s| format!("line {}", line_of(s.start)))
            .unwrap_or_else(|| "(file)".into());
        return Err(ConfigError::new(
            file,
            field,
            format!("not valid TOML: {}", e.message().trim()),
        ));
    }
    toml::from_str(text).map_err(|e| {
        let msg = e.message().trim().to_string();
        let Some(span) = e.span() else {
            return ConfigError::new(file, "(file)", reword(&msg));
        };
        let (mut path, token) = key_path_at(text, span.start);
        let line = line_of(span.start);
        // `missing field` and `unknown field` name a key of the table the error points at.
        let key = |prefix: &str| {
            msg.strip_prefix(prefix)
                .and_then(|r| r.split('`').next())
                .map(str::to_string)
        };
        if let Some(k) = key("missing field `") {
            if token == Token::Key {
                path.pop(); // the error points at the table's first key: the table is its parent
            }
            path.push(k);
        } else if let Some(k) = key("unknown field `") {
            if path.last() != Some(&k) {
                path.push(k);
            }
        }
        let field = join_path(&path);
        let field = if field.is_empty() {
            "(top level)".to_string()
        } else {
            field
        };
        ConfigError::new(file, field, format!("{} (line {line})", reword(&msg)))
    })
}

/// Rewords serde's messages as "expected …, got …" in TOML terms.
fn reword(msg: &str) -> String {
    let nice = |expected: &str| -> String {
        let e = expected.trim();
        if e.starts_with("struct ") || e.starts_with("internally tagged enum ") || e == "a map" {
            "a table".into()
        } else if e.starts_with("enum ") {
            "a string naming a variant".into()
        } else {
            match e {
                "f64" | "f32" => "a number".into(),
                "u64" | "usize" | "u32" | "u16" | "u8" => "a whole number ≥ 0".into(),
                "a sequence" => "an array".into(),
                _ => e.to_string(),
            }
        }
    };
    let got = |g: &str| -> String {
        match g.trim() {
            "map" => "a table".into(),
            "sequence" => "an array".into(),
            g => g.to_string(),
        }
    };
    for prefix in ["invalid type: ", "invalid value: "] {
        if let Some(rest) = msg.strip_prefix(prefix) {
            if let Some((g, e)) = rest.rsplit_once(", expected ") {
                return format!("expected {}, got {}", nice(e), got(g));
            }
        }
    }
    if let Some(rest) = msg.strip_prefix("invalid length ") {
        if let Some((n, e)) = rest.split_once(", expected ") {
            return format!("expected {}, got {n} item(s)", nice(e));
        }
    }
    if let Some(rest) = msg.strip_prefix("unknown field ") {
        if let Some((k, e)) = rest.split_once(", expected ") {
            return format!("expected {e}, got unknown key {k}");
        }
        if let Some((k, _)) = rest.split_once(", there are no fields") {
            return format!("expected no keys here, got unknown key {k}");
        }
    }
    if let Some(rest) = msg.strip_prefix("unknown variant ") {
        if let Some((v, e)) = rest.split_once(", expected ") {
            return format!("expected {e}, got {v}");
        }
    }
    if msg.starts_with("missing field ") {
        return "is required but missing".into();
    }
    if let Some(v) = msg.strip_suffix(" is not a finite number") {
        return format!("expected a finite number, got {v}");
    }
    msg.to_string()
}

/// What [`key_path_at`] found at the offset.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Token {
    None,
    Header,
    Key,
    Value,
}

/// Joins a key path, array indices (`[2]`) without a dot.
fn join_path(path: &[String]) -> String {
    let mut s = String::new();
    for p in path {
        if !s.is_empty() && !p.starts_with('[') {
            s.push('.');
        }
        s.push_str(p);
    }
    s
}

/// The key path (e.g. `["wall[1]", "shape", "normal", "[2]"]`) of the last header, key or value
/// that starts at or before byte `offset` of a syntactically valid TOML text, and which kind of
/// token that is. A small scan of headers, keys, strings and brackets; best effort, for messages.
fn key_path_at(text: &str, offset: usize) -> (Vec<String>, Token) {
    let mut s = Scan {
        t: text,
        b: text.as_bytes(),
        i: 0,
        off: offset,
        best: (Vec::new(), Token::None),
    };
    s.document();
    s.best
}

struct Scan<'a> {
    t: &'a str,
    b: &'a [u8],
    i: usize,
    off: usize,
    best: (Vec<String>, Token),
}

impl Scan<'_> {
    fn at(&self) -> u8 {
        self.b.get(self.i).copied().unwrap_or(0)
    }
    fn at_end(&self) -> bool {
        self.i >= self.b.len()
    }
    /// Records a token starting at `start`; `None` (stop) once past the offset.
    fn mark(&mut self, start: usize, path: &[String], token: Token) -> Option<()> {
        if start > self.off {
            return None;
        }
        self.best = (path.to_vec(), token);
        Some(())
    }
    fn skip_ws(&mut self) {
        while matches!(self.at(), b' ' | b'\t') {
            self.i += 1;
        }
    }
    /// Whitespace, newlines and comments.
    fn skip_blank(&mut self) {
        loop {
            match self.at() {
                b' ' | b'\t' | b'\r' | b'\n' => self.i += 1,
                b'#' => {
                    while !self.at_end() && self.at() != b'\n' {
                        self.i += 1;
                    }
                }
                _ => return,
            }
        }
    }
    fn string(&mut self) {
        let q = self.at();
        let basic = q == b'"';
        if self.b.get(self.i + 1) == Some(&q) && self.b.get(self.i + 2) == Some(&q) {
            self.i += 3;
            while !self.at_end() {
                if basic && self.at() == b'\\' {
                    self.i += 2;
                } else if self.b[self.i..].starts_with(&[q, q, q]) {
                    self.i += 3;
                    // Up to two more quotes belong to the content.
                    for _ in 0..2 {
                        if self.at() == q {
                            self.i += 1;
                        }
                    }
                    return;
                } else {
                    self.i += 1;
                }
            }
        } else {
            self.i += 1;
            while !self.at_end() && self.at() != q && self.at() != b'\n' {
                self.i += if basic && self.at() == b'\\' { 2 } else { 1 };
            }
            self.i += 1;
        }
    }
    /// A (dotted) key; an empty vector if there is none here.
    fn key(&mut self) -> Vec<String> {
        let mut out = Vec::new();
        loop {
            self.skip_ws();
            let start = self.i;
            if matches!(self.at(), b'"' | b'\'') {
                self.string();
                let end = self.i.saturating_sub(1).max(start + 1);
                out.push(self.t.get(start + 1..end).unwrap_or("").to_string());
            } else {
                while self.at().is_ascii_alphanumeric() || matches!(self.at(), b'_' | b'-') {
                    self.i += 1;
                }
                if self.i == start {
                    break;
                }
                out.push(self.t.get(start..self.i).unwrap_or("").to_string());
            }
            self.skip_ws();
            if self.at() == b'.' {
                self.i += 1;
            } else {
                break;
            }
        }
        out
    }
    fn document(&mut self) -> Option<()> {
        let mut table: Vec<String> = Vec::new();
        // Plain header path (`wall.shape`) → index of the last element of that array of tables.
        let mut arrays: HashMap<String, usize> = HashMap::new();
        loop {
            self.skip_blank();
            if self.at_end() {
                return Some(());
            }
            let start = self.i;
            if self.at() == b'[' {
                let double = self.b.get(self.i + 1) == Some(&b'[');
                self.i += if double { 2 } else { 1 };
                let keys = self.key();
                while !self.at_end() && self.at() != b'\n' && self.at() != b'#' {
                    self.i += 1;
                }
                let plain = keys.join(".");
                if double {
                    let n = arrays.get(&plain).map_or(0, |n| n + 1);
                    let sub = format!("{plain}.");
                    arrays.retain(|k, _| !k.starts_with(&sub));
                    arrays.insert(plain, n);
                }
                table = (0..keys.len())
                    .map(|j| match arrays.get(&keys[..=j].join(".")) {
                        Some(n) => format!("{}[{n}]", keys[j]),
                        None => keys[j].clone(),
                    })
                    .collect();
                self.mark(start, &table, Token::Header)?;
            } else {
                let keys = self.key();
                if keys.is_empty() {
                    self.i += 1; // not valid TOML; move on
                    continue;
                }
                let mut path = table.clone();
                path.extend(keys);
                self.mark(start, &path, Token::Key)?;
                self.skip_ws();
                if self.at() == b'=' {
                    self.i += 1;
                }
                self.value(&mut path)?;
            }
        }
    }
    fn value(&mut self, path: &mut Vec<String>) -> Option<()> {
        self.skip_ws();
        self.mark(self.i, path, Token::Value)?;
        match self.at() {
            b'{' => {
                self.i += 1;
                loop {
                    self.skip_blank();
                    match self.at() {
                        b'}' => {
                            self.i += 1;
                            break;
                        }
                        b',' => self.i += 1,
                        _ if self.at_end() => break,
                        _ => {
                            let start = self.i;
                            let keys = self.key();
                            if keys.is_empty() {
                                self.i += 1;
                                continue;
                            }
                            let n = path.len();
                            path.extend(keys);
                            self.mark(start, path, Token::Key)?;
                            self.skip_ws();
                            if self.at() == b'=' {
                                self.i += 1;
                            }
                            self.value(path)?;
                            path.truncate(n);
                        }
                    }
                }
            }
            b'[' => {
                self.i += 1;
                let mut k = 0;
                loop {
                    self.skip_blank();
                    match self.at() {
                        b']' => {
                            self.i += 1;
                            break;
                        }
                        b',' => {
                            self.i += 1;
                            k += 1;
                        }
                        _ if self.at_end() => break,
                        _ => {
                            let start = self.i;
                            path.push(format!("[{k}]"));
                            self.value(path)?;
                            path.pop();
                            if self.i == start {
                                self.i += 1;
                            }
                        }
                    }
                }
            }
            b'"' | b'\'' => self.string(),
            _ => {
                while !self.at_end()
                    && !matches!(self.at(), b',' | b']' | b'}' | b'\n' | b'\r' | b'#')
                {
                    self.i += 1;
                }
            }
        }
        Some(())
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
    // (A syntax error is reported by `parse_toml` below.)
    let table = text.parse::<toml::Table>().ok();
    if text.trim().is_empty() || table.as_ref().is_some_and(|t| t.is_empty()) {
        return Err(ConfigError::new(
            file,
            "(file)",
            "is empty (only blank lines or comments; expected a [simulation] table at least)",
        ));
    }
    if table.is_some_and(|t| !t.contains_key("simulation")) {
        return Err(ConfigError::new(
            file,
            "simulation",
            "expected a [simulation] table, got none",
        ));
    }
    let sc: Scenario = parse_toml(text, file)?;
    build(sc, text, file, dir)
}

/// The material table of a material file: `"table1"` (built in), or a path relative to `dir`.
pub fn materials(spec: &str, dir: &Path) -> Result<MaterialTable, ConfigError> {
    let mut sc: Scenario = parse_toml("[simulation]\nsteps = 1\n", "(materials)")?;
    sc.materials = spec.to_string();
    material_table(&sc, spec, dir)
}

/// The material table of a material-file text (`[[material]]`, `[[pair]]`); `file` names it in
/// errors.
pub fn materials_from_str(text: &str, file: &str) -> Result<MaterialTable, ConfigError> {
    let sc: Scenario = parse_toml(
        &format!("materials = \"none\"\n{text}\n[simulation]\nsteps = 1\n"),
        file,
    )?;
    material_table(&sc, file, Path::new("."))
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
    let (base_text, base_name) = match sc.materials.as_str() {
        "none" => (String::new(), String::new()),
        "table1" => (
            TABLE1.to_string(),
            "materials/table1.toml (built in)".to_string(),
        ),
        p => {
            let pb: PathBuf = dir.join(p);
            let t = std::fs::read_to_string(&pb).map_err(|e| {
                ConfigError::new(
                    file,
                    "materials",
                    format!(
                        "expected \"table1\", \"none\" or a readable material file, got \"{p}\" ('{}': {e})",
                        pb.display()
                    ),
                )
            })?;
            (t, pb.display().to_string())
        }
    };
    let base: MatFile = if base_text.trim().is_empty() {
        MatFile {
            material: Vec::new(),
            pair: Vec::new(),
        }
    } else {
        parse_toml(&base_text, &base_name)?
    };
    let key = |q: &PairDef| {
        let mut k = q.materials.clone();
        k.sort();
        k
    };
    // Each entry with its source file and its field name there; names are unique within a file.
    let mut mats: Vec<&MaterialDef> = Vec::new();
    let mut pairs: Vec<(&PairDef, &str, String)> = Vec::new();
    for (defs, src) in [(&base.material, base_name.as_str()), (&sc.material, file)] {
        for (k, m) in defs.iter().enumerate() {
            let field = format!("material[{k}] '{}'", m.name);
            if let Some(j) = defs[..k].iter().position(|x| x.name == m.name) {
                return Err(ConfigError::new(
                    src,
                    field,
                    format!(
                        "material '{}' is defined twice (first as material[{j}])",
                        m.name
                    ),
                ));
            }
            if !positive(m.density.0) {
                return Err(ConfigError::new(
                    src,
                    format!("{field}.density"),
                    format!("expected > 0 kg/m3, got {}", m.density.0),
                ));
            }
            // Scenario entries override same-named materials of the material file.
            mats.retain(|x| x.name != m.name);
            mats.push(m);
        }
    }
    for (defs, src) in [(&base.pair, base_name.as_str()), (&sc.pair, file)] {
        for (k, p) in defs.iter().enumerate() {
            let field = format!("pair[{k}] {:?}", p.materials);
            if let Some(j) = defs[..k].iter().position(|q| key(q) == key(p)) {
                return Err(ConfigError::new(
                    src,
                    field,
                    format!(
                        "the pair {:?} is defined twice (first as pair[{j}])",
                        p.materials
                    ),
                ));
            }
            // Scenario entries override the material file's pair of the same two materials.
            pairs.retain(|x| key(x.0) != key(p));
            pairs.push((p, src, field));
        }
    }
    let names: Vec<String> = mats.iter().map(|m| m.name.clone()).collect();
    let n = names.len();
    let mut laws = vec![None; n * n];
    for &(p, src, ref field) in &pairs {
        let ia = names.iter().position(|x| *x == p.materials[0]);
        let ib = names.iter().position(|x| *x == p.materials[1]);
        let (Some(a), Some(b)) = (ia, ib) else {
            let unknown = if ia.is_none() {
                &p.materials[0]
            } else {
                &p.materials[1]
            };
            return Err(ConfigError::new(
                src,
                format!("{field}.materials"),
                format!(
                    "expected known material names ({}), got unknown '{unknown}'",
                    names.join(", ")
                ),
            ));
        };
        match p.normal {
            Normal::Linear { e_star, .. } if !positive(e_star) => {
                return Err(ConfigError::new(
                    src,
                    format!("{field}.normal.e_star"),
                    format!("expected > 0 Pa, got {e_star}"),
                ))
            }
            Normal::LinearFixed { kn } if !positive(kn) => {
                return Err(ConfigError::new(
                    src,
                    format!("{field}.normal.kn"),
                    format!("expected > 0 N/m, got {kn}"),
                ))
            }
            Normal::Hertz { e_star, .. } if !positive(e_star) => {
                return Err(ConfigError::new(
                    src,
                    format!("{field}.normal.e_star"),
                    format!("expected > 0 Pa, got {e_star}"),
                ))
            }
            Normal::Hertz { poisson, .. } if !(-1.0 < poisson && poisson < 0.5) => {
                return Err(ConfigError::new(
                    src,
                    format!("{field}.normal.poisson"),
                    format!("expected a Poisson ratio in (−1, 0.5), got {poisson}"),
                ))
            }
            _ => {}
        }
        let Tangential::Coulomb { kappa, mu } = p.tangential;
        if !(kappa > 0.0 && kappa.is_finite()) {
            return Err(ConfigError::new(
                src,
                format!("{field}.tangential.kappa"),
                format!("expected a finite number > 0 (kn/ks), got {kappa}"),
            ));
        }
        if !(mu >= 0.0 && mu.is_finite()) {
            return Err(ConfigError::new(
                src,
                format!("{field}.tangential.mu"),
                format!("expected a finite number ≥ 0, got {mu}"),
            ));
        }
        if let Some(crate::physics::contact::Rolling::Rrlinear { mu_r }) = p.rolling {
            if !(mu_r >= 0.0 && mu_r.is_finite()) {
                return Err(ConfigError::new(
                    src,
                    format!("{field}.rolling.mu_r"),
                    format!("expected a finite number ≥ 0, got {mu_r}"),
                ));
            }
        }
        if let Some(crate::physics::contact::Damping::Viscous { ratio }) = p.damping {
            if !(0.0..1.0).contains(&ratio) {
                return Err(ConfigError::new(
                    src,
                    format!("{field}.damping.ratio"),
                    format!("expected a damping ratio in [0, 1), got {ratio}"),
                ));
            }
        }
        if let Some(crate::physics::contact::Cohesion::Constant { stress }) = p.cohesion {
            if !(stress >= 0.0 && stress.is_finite()) {
                return Err(ConfigError::new(
                    src,
                    format!("{field}.cohesion.stress"),
                    format!("expected a finite stress ≥ 0 Pa, got {stress}"),
                ));
            }
        }
        let law = PairLaw {
            normal: p.normal,
            tangential: p.tangential,
            rolling: p.rolling,
            damping: p.damping,
            cohesion: p.cohesion,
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
                format!(
                    "unknown material '{name}' (known: {})",
                    materials.names.join(", ")
                ),
            )
        })
    };
    let sim = &sc.simulation;
    if !(0.0..1.0).contains(&sim.damping) {
        return Err(ConfigError::new(
            file,
            "simulation.damping",
            format!("must be in [0, 1), got {}", sim.damping),
        ));
    }
    if !(sim.dt_safety > 0.0 && sim.dt_safety <= 1.0) {
        return Err(ConfigError::new(
            file,
            "simulation.dt_safety",
            format!("must be in (0, 1], got {}", sim.dt_safety),
        ));
    }
    if let InertiaRule::Union { angular_nodes } = sim.clump_inertia {
        if angular_nodes < 4 {
            return Err(ConfigError::new(
                file,
                "simulation.clump_inertia.angular_nodes",
                format!("must be ≥ 4, got {angular_nodes}"),
            ));
        }
    }
    let gravity = finite3(
        file,
        "simulation.gravity",
        Vec3::new(sim.gravity[0].0, sim.gravity[1].0, sim.gravity[2].0),
    )?;
    if sc.output.history_every == 0 {
        return Err(ConfigError::new(
            file,
            "output.history_every",
            "must be ≥ 1 step, got 0",
        ));
    }

    // Walls.
    let mut walls = Vec::new();
    for (k, w) in sc.wall.iter().enumerate() {
        let f = format!("wall[{k}] '{}'", w.name);
        if let Some(j) = sc.wall[..k].iter().position(|x| x.name == w.name) {
            return Err(ConfigError::new(
                file,
                f,
                format!("wall name '{}' is used twice (first by wall[{j}])", w.name),
            ));
        }
        let m = mat(&format!("{f}.material"), &w.material)?;
        let shape = match &w.shape {
            ShapeDef::Plane { point, normal } => WallShape::Plane {
                point: finite3(file, &format!("{f}.shape.point"), v3(point))?,
                normal: unit_vector(file, &format!("{f}.shape.normal"), normal)?,
            },
            ShapeDef::Cylinder {
                base,
                axis,
                radius,
                height,
            } => {
                if !positive(radius.0) {
                    return Err(ConfigError::new(
                        file,
                        format!("{f}.shape.radius"),
                        format!("must be > 0 m, got {}", radius.0),
                    ));
                }
                if !positive(height.0) {
                    return Err(ConfigError::new(
                        file,
                        format!("{f}.shape.height"),
                        format!("must be > 0 m, got {}", height.0),
                    ));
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
            MotionDef::Servo {
                target_force,
                target_stress,
                area,
                gain,
                max_speed,
            } => {
                let WallShape::Plane { normal, .. } = shape else {
                    return Err(ConfigError::new(
                        file,
                        format!("{f}.motion"),
                        "a servo needs a plane wall",
                    ));
                };
                let target = match (target_force, target_stress, area) {
                    (Some(t), None, None) => t.0,
                    (None, Some(s), Some(a)) if a.0 > 0.0 => s.0 * a.0,
                    (None, Some(_), None) => {
                        return Err(ConfigError::new(
                            file,
                            format!("{f}.motion.area"),
                            "target_stress needs area > 0 (e.g. \"3848 mm2\"), got none",
                        ))
                    }
                    (None, Some(_), Some(a)) => {
                        return Err(ConfigError::new(
                            file,
                            format!("{f}.motion.area"),
                            format!(
                                "target_stress needs area > 0 (e.g. \"3848 mm2\"), got {} m2",
                                a.0
                            ),
                        ))
                    }
                    (t, s, a) => {
                        let given: Vec<&str> = [
                            (t.is_some(), "target_force"),
                            (s.is_some(), "target_stress"),
                            (a.is_some(), "area"),
                        ]
                        .into_iter()
                        .filter_map(|(g, name)| g.then_some(name))
                        .collect();
                        return Err(ConfigError::new(
                            file,
                            format!("{f}.motion"),
                            format!(
                                "a servo needs exactly one of target_force, or target_stress with area, got {}",
                                if given.is_empty() { "none of them".to_string() } else { given.join(" and ") }
                            ),
                        ));
                    }
                };
                if !(*gain > 0.0 && gain.is_finite()) {
                    return Err(ConfigError::new(
                        file,
                        format!("{f}.motion.gain"),
                        format!("must be > 0 m/(s·N), got {gain}"),
                    ));
                }
                if !positive(max_speed.0) {
                    return Err(ConfigError::new(
                        file,
                        format!("{f}.motion.max_speed"),
                        format!("must be > 0 m/s, got {}", max_speed.0),
                    ));
                }
                WallMotion::Servo {
                    direction: normal,
                    target,
                    gain: *gain,
                    max_speed: max_speed.0,
                }
            }
        };
        walls.push(Wall::new(w.name.clone(), shape, motion, m));
    }
    // Facing planes must leave room between them.
    for a in 0..walls.len() {
        for b in a + 1..walls.len() {
            if let (
                WallShape::Plane {
                    point: pa,
                    normal: na,
                },
                WallShape::Plane {
                    point: pb,
                    normal: nb,
                },
            ) = (&walls[a].shape, &walls[b].shape)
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
        if !positive(s.radius.0) {
            return Err(ConfigError::new(
                file,
                format!("{f}.radius"),
                format!("must be > 0 m, got {}", s.radius.0),
            ));
        }
        specs.push((
            BodySpec {
                spheres: vec![(
                    finite3(file, &format!("{f}.centre"), v3(&s.centre))?,
                    s.radius.0,
                )],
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
    let n_before_fibres = specs.len();
    let mut fibre_sizes = Vec::new();
    for (k, fd) in sc.fibre.iter().enumerate() {
        let f = format!("fibre[{k}]");
        let m = mat(&format!("{f}.material"), &fd.material)?;
        let dir = unit_vector(file, &format!("{f}.direction"), &fd.direction)?;
        let c = finite3(file, &format!("{f}.centre"), v3(&fd.centre))?;
        if !positive(fd.width.0) {
            return Err(ConfigError::new(
                file,
                format!("{f}.width"),
                format!("must be > 0 m, got {}", fd.width.0),
            ));
        }
        if !fd.length.0.is_finite() || fd.length.0 <= fd.width.0 {
            return Err(ConfigError::new(
                file,
                format!("{f}.length"),
                format!(
                    "must exceed the width {} m, got {}",
                    fd.width.0, fd.length.0
                ),
            ));
        }
        if fd.spheres < 2 {
            return Err(ConfigError::new(
                file,
                format!("{f}.spheres"),
                format!("must be ≥ 2, got {}", fd.spheres),
            ));
        }
        let r = 0.5 * fd.width.0;
        let span = fd.length.0 - fd.width.0;
        let step = span / (fd.spheres - 1) as f64;
        for q in 0..fd.spheres {
            let x = c + dir * (-0.5 * span + step * q as f64);
            specs.push((
                BodySpec {
                    spheres: vec![(x, r)],
                    material: m,
                    velocity: v3v(&fd.velocity),
                    omega: Vec3::zeros(),
                    blocked: 0,
                },
                f.clone(),
            ));
        }
        fibre_sizes.push(fd.spheres);
    }
    if specs.is_empty() {
        return Err(ConfigError::new(
            file,
            "(bodies)",
            "the scenario has no [[sphere]], [[clump]] or [[generate]] entry",
        ));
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
                            format!(
                                "a sphere (centre {:?}, r = {r:e} m) lies behind wall '{}'",
                                [c.x, c.y, c.z],
                                w.name
                            ),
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
    let rmin = state
        .spheres
        .radius
        .iter()
        .cloned()
        .fold(f64::INFINITY, f64::min);
    let rmax = state.spheres.radius.iter().cloned().fold(0.0, f64::max);
    let bond_params = sc.bond.unwrap_or_default();
    if !(positive(bond_params.kn_bar)
        && positive(bond_params.ks_bar)
        && positive(bond_params.radius_multiplier))
    {
        return Err(ConfigError::new(
            file,
            "bond",
            format!(
                "kn_bar, ks_bar (N/m³) and radius_multiplier must be > 0, got {}, {}, {}",
                bond_params.kn_bar, bond_params.ks_bar, bond_params.radius_multiplier
            ),
        ));
    }
    // Sphere index of the first fibre sphere: fibres were added after every other body.
    let first_fibre_sphere: u32 = specs[..n_before_fibres]
        .iter()
        .map(|(s, _)| s.spheres.len() as u32)
        .sum();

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
                    law.dt_stiffness(r, None)
                } else {
                    [
                        law.dt_stiffness(r, Some(r)),
                        law.dt_stiffness(r, Some(rmax)),
                        law.dt_stiffness(r, Some(rmin)),
                    ]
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
    // Bonds: axial √(m/(k̄n·A')), shear √(m/(k̄s·A')) and bending √(I_s/(k̄n·I)) of a fibre sphere.
    if !fibre_sizes.is_empty() {
        let s0 = first_fibre_sphere as usize;
        let r = state.spheres.radius[s0];
        let m = state.bodies.mass[state.spheres.body[s0] as usize];
        let sec = crate::physics::bond::parallel_bond::Section::new(&bond_params, r, r);
        let kax = bond_params.kn_bar.max(bond_params.ks_bar) * sec.area;
        let i_s = 0.4 * m * r * r;
        for (dtc, what) in [
            ((m / kax).sqrt(), "fibre bonds (axial/shear)"),
            (
                (i_s / (bond_params.kn_bar * sec.i)).sqrt(),
                "fibre bonds (bending)",
            ),
        ] {
            if dtc < dt_crit {
                dt_crit = dtc;
                crit_what = what.to_string();
            }
        }
    }
    let dt = match sim.dt {
        Some(t) => {
            if !positive(t.0) {
                return Err(ConfigError::new(
                    file,
                    "simulation.dt",
                    format!("must be > 0 s, got {}", t.0),
                ));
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
        (Some(d), None) => {
            return Err(ConfigError::new(
                file,
                "simulation.duration",
                format!("must be > 0 s, got {}", d.0),
            ))
        }
        (None, Some(n)) => {
            return Err(ConfigError::new(
                file,
                "simulation.steps",
                format!("must be ≥ 1, got {n}"),
            ))
        }
        (Some(_), Some(_)) => {
            return Err(ConfigError::new(
                file,
                "simulation.duration/steps",
                "expected exactly one of duration (e.g. \"0.1 s\") or steps, got both",
            ))
        }
        (None, None) => {
            return Err(ConfigError::new(
                file,
                "simulation.duration/steps",
                "expected exactly one of duration (e.g. \"0.1 s\") or steps, got neither",
            ))
        }
    };
    let skin = match sim.skin {
        Some(s) if s.0 > 0.0 && s.0.is_finite() => s.0,
        Some(s) => {
            return Err(ConfigError::new(
                file,
                "simulation.skin",
                format!("must be > 0 m, got {}", s.0),
            ))
        }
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
        rotation: sim.rotation_scheme,
    };
    let mut world = World::new(state, walls, materials, params);
    world.bonds.params = bond_params;
    let mut first = first_fibre_sphere;
    for n in fibre_sizes {
        world.add_fibre(first, n);
        first += n;
    }
    Ok(Loaded {
        world,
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
        return Err(ConfigError::new(
            file,
            field,
            "needs at least one sphere [x, y, z, r], got none",
        ));
    }
    let mut out = Vec::with_capacity(m.len());
    for (k, s) in m.iter().enumerate() {
        if !s.iter().all(|x| x.is_finite()) {
            return Err(ConfigError::new(
                file,
                format!("{field}[{k}]"),
                format!("must be four finite numbers [x, y, z, r] in metres, got {s:?}"),
            ));
        }
        if !positive(s[3]) {
            return Err(ConfigError::new(
                file,
                format!("{field}[{k}]"),
                format!("radius must be > 0 m, got {}", s[3]),
            ));
        }
        out.push((Vec3::new(s[0], s[1], s[2]), s[3]));
    }
    Ok(out)
}

fn check_region(file: &str, field: &str, r: &Region) -> Result<(Vec3, Vec3), ConfigError> {
    let (lo, hi) = (v3(&r.min), v3(&r.max));
    for k in 0..3 {
        if !(hi[k] > lo[k] && (hi[k] - lo[k]).is_finite()) {
            return Err(ConfigError::new(
                file,
                format!("{field}.region"),
                format!(
                    "expected max > min on every axis (and a finite extent), got min {:e} m, max {:e} m on axis {}",
                    lo[k],
                    hi[k],
                    ["x", "y", "z"][k]
                ),
            ));
        }
    }
    Ok((lo, hi))
}

/// `count ≥ 1`, and `count` non-overlapping balls of radius `r` can fit in the box `[lo, hi]`:
/// their volume may not exceed the densest packing fraction π/√18 ≈ 0.7405 of the box (checked
/// before anything is allocated, so a huge count fails at once).
fn check_count(
    file: &str,
    f: &str,
    count: usize,
    r: f64,
    lo: Vec3,
    hi: Vec3,
    what: &str,
) -> Result<(), ConfigError> {
    if count == 0 {
        return Err(ConfigError::new(
            file,
            format!("{f}.count"),
            "must be ≥ 1, got 0",
        ));
    }
    let ball = 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
    let room = std::f64::consts::PI / 18f64.sqrt() * (hi - lo).iter().product::<f64>();
    if count as f64 * ball > room {
        return Err(ConfigError::new(
            file,
            format!("{f}.count"),
            format!(
                "expected at most {} {what} (the densest packing of the region), got {count}: enlarge the region or lower the count",
                (room / ball).floor()
            ),
        ));
    }
    Ok(())
}

/// Random sequential insertion without overlap, with a cell hash for the overlap test.
fn place_random<R: Rng>(
    rng: &mut R,
    lo: Vec3,
    hi: Vec3,
    radii: &[f64],
    existing: &[(Vec3, f64)],
) -> Option<Vec<Vec3>> {
    let rmax = radii
        .iter()
        .cloned()
        .fold(0.0, f64::max)
        .max(existing.iter().map(|e| e.1).fold(0.0, f64::max));
    let cell = 2.0 * rmax.max(1e-30);
    let key = |p: &Vec3| {
        (
            (p.x / cell).floor() as i64,
            (p.y / cell).floor() as i64,
            (p.z / cell).floor() as i64,
        )
    };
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
            let c =
                s.spheres.iter().fold(Vec3::zeros(), |a, (p, _)| a + p) / s.spheres.len() as f64;
            let r = s
                .spheres
                .iter()
                .map(|(p, r)| (p - c).norm() + r)
                .fold(0.0, f64::max);
            (c, r)
        })
        .collect();
    match g {
        GenerateDef::RandomSpheres {
            count,
            radius_min,
            radius_max,
            material,
            region,
        } => {
            let m = mat(&format!("{f}.material"), material)?;
            if !(radius_min.0 > 0.0 && radius_max.0 >= radius_min.0) {
                return Err(ConfigError::new(
                    file,
                    format!("{f}.radius_min"),
                    format!(
                        "need 0 < radius_min ≤ radius_max, got {} and {} m",
                        radius_min.0, radius_max.0
                    ),
                ));
            }
            let (lo, hi) = check_region(file, f, region)?;
            if (0..3).any(|k| hi[k] - lo[k] < 2.0 * radius_max.0) {
                return Err(ConfigError::new(
                    file,
                    format!("{f}.region"),
                    "is smaller than one sphere diameter on some axis",
                ));
            }
            check_count(
                file,
                f,
                *count,
                radius_min.0,
                lo,
                hi,
                "spheres of radius_min",
            )?;
            let radii: Vec<f64> = (0..*count)
                .map(|_| {
                    if radius_max.0 > radius_min.0 {
                        rng.gen_range(radius_min.0..radius_max.0)
                    } else {
                        radius_min.0
                    }
                })
                .collect();
            let pos = place_random(rng, lo, hi, &radii, &existing).ok_or_else(|| {
                ConfigError::new(file, format!("{f}.count"), format!("{count} spheres do not fit in the region without overlap: enlarge the region or lower the count"))
            })?;
            for (p, r) in pos.into_iter().zip(radii) {
                specs.push((
                    BodySpec {
                        spheres: vec![(p, r)],
                        material: m,
                        velocity: Vec3::zeros(),
                        omega: Vec3::zeros(),
                        blocked: 0,
                    },
                    f.to_string(),
                ));
            }
        }
        GenerateDef::RandomClumps {
            count,
            template,
            material,
            region,
        } => {
            let m = mat(&format!("{f}.material"), material)?;
            let members = check_members(file, &format!("{f}.template"), template)?;
            let (lo, hi) = check_region(file, f, region)?;
            let c = members.iter().fold(Vec3::zeros(), |a, (p, _)| a + p) / members.len() as f64;
            let rb = members
                .iter()
                .map(|(p, r)| (p - c).norm() + r)
                .fold(0.0, f64::max);
            if (0..3).any(|k| hi[k] - lo[k] < 2.0 * rb) {
                return Err(ConfigError::new(
                    file,
                    format!("{f}.region"),
                    "is smaller than one clump on some axis",
                ));
            }
            check_count(
                file,
                f,
                *count,
                rb,
                lo,
                hi,
                "bounding spheres of the template",
            )?;
            let pos = place_random(rng, lo, hi, &vec![rb; *count], &existing).ok_or_else(|| {
                ConfigError::new(file, format!("{f}.count"), format!("{count} clumps do not fit in the region without overlap: enlarge the region or lower the count"))
            })?;
            for p in pos {
                // Uniform random orientation from a normalised 4-D Gaussian.
                let q = loop {
                    let v: [f64; 4] = [0, 1, 2, 3].map(|_| rng.gen_range(-1.0..1.0));
                    let n2: f64 = v.iter().map(|x| x * x).sum();
                    if n2 > 1e-6 && n2 <= 1.0 {
                        break nalgebra::UnitQuaternion::from_quaternion(
                            nalgebra::Quaternion::new(v[0], v[1], v[2], v[3]),
                        );
                    }
                };
                let spheres = members
                    .iter()
                    .map(|(x, r)| (p + q.transform_vector(&(x - c)), *r))
                    .collect();
                specs.push((
                    BodySpec {
                        spheres,
                        material: m,
                        velocity: Vec3::zeros(),
                        omega: Vec3::zeros(),
                        blocked: 0,
                    },
                    f.to_string(),
                ));
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn path_at(text: &str, needle: &str) -> (String, Token) {
        let (p, t) = key_path_at(text, text.find(needle).expect("needle in text"));
        (join_path(&p), t)
    }

    #[test]
    fn key_paths_of_headers_keys_and_values() {
        let t = r#"# a comment with [brackets] and "quotes"
materials = "none"
[simulation]
steps = 10 # trailing comment
gravity = [0, 0, "x"]

[[sphere]]
radius = 1
[[sphere]]
"quoted key" = 2
centre = [
  0, # first
  "]{",
  nan,
]
[[wall]]
shape = { kind = "plane", point = [0, 0, 0], normal = [0, 0, "n"] }
[[wall]]
[wall.motion]
kind = "servo"
[[wall.extra]]
a.b = 'lit'
[[wall.extra]]
c = """multi
line = [ not a key ]"""
d = 1
"#;
        assert_eq!(path_at(t, "materials"), ("materials".into(), Token::Key));
        assert_eq!(
            path_at(t, "[simulation]"),
            ("simulation".into(), Token::Header)
        );
        assert_eq!(path_at(t, "10"), ("simulation.steps".into(), Token::Value));
        assert_eq!(
            path_at(t, "\"x\""),
            ("simulation.gravity[2]".into(), Token::Value)
        );
        assert_eq!(
            path_at(t, "radius"),
            ("sphere[0].radius".into(), Token::Key)
        );
        assert_eq!(
            path_at(t, "\"quoted key\""),
            ("sphere[1].quoted key".into(), Token::Key)
        );
        assert_eq!(
            path_at(t, "nan"),
            ("sphere[1].centre[2]".into(), Token::Value)
        );
        assert_eq!(path_at(t, "{ kind"), ("wall[0].shape".into(), Token::Value));
        assert_eq!(
            path_at(t, "\"n\""),
            ("wall[0].shape.normal[2]".into(), Token::Value)
        );
        assert_eq!(
            path_at(t, "\"servo\""),
            ("wall[1].motion.kind".into(), Token::Value)
        );
        assert_eq!(
            path_at(t, "'lit'"),
            ("wall[1].extra[0].a.b".into(), Token::Value)
        );
        assert_eq!(
            path_at(t, "d = 1"),
            ("wall[1].extra[1].d".into(), Token::Key)
        );
    }

    fn err(text: &str) -> String {
        from_str(text, "t.toml", Path::new("."))
            .expect_err("must be refused")
            .to_string()
    }

    #[test]
    fn parse_errors_name_the_field() {
        let sphere = "[[sphere]]\ncentre = [0, 0, 0.001]\nradius = 0.0005\nmaterial = \"sand\"\n";
        let e = err(&format!("[simulation]\nsteps = 1\n{sphere}[[sphere]]\ncentre = [0, 0, 0.003]\nradius = true\nmaterial = \"sand\"\n"));
        assert!(
            e.starts_with("t.toml: sphere[1].radius: expected a number in m"),
            "{e}"
        );
        assert!(e.contains("got boolean `true` (line 9)"), "{e}");
        let e = err(&format!("[simulation]\nsteps = 1\n{sphere}[[sphere]]\ncentre = [0, 0, 0.003]\nmaterial = \"sand\"\n"));
        assert!(
            e.starts_with("t.toml: sphere[1].radius: is required but missing"),
            "{e}"
        );
        let e = err(&format!(
            "[simulation]\nsteps = 1\n[output]\nvtk = 1\n{sphere}"
        ));
        assert!(
            e.starts_with("t.toml: output.vtk: expected a boolean, got integer `1`"),
            "{e}"
        );
        let e = err(&format!(
            "[simulation]\nsteps = 1\nseed = 1979-05-27\n{sphere}"
        ));
        assert!(e.starts_with("t.toml: simulation.seed: "), "{e}");
        let e = err("[simulation\nsteps = 1\n");
        assert!(e.starts_with("t.toml: line 1: not valid TOML"), "{e}");
    }
}

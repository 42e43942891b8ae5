//! The direct-shear run description: a TOML file (or a built-in preset) with units at the edge.
//!
//! A file may start from a preset (`preset = "mini"` or `"paper"`) and override any field; the
//! presets are the files `scenarios/shear_mini.toml` and `scenarios/shear_paper.toml`, built into
//! the binary. Every length, stress and speed may carry a unit (`"70 mm"`, `"100 kPa"`,
//! `"0.8 mm/min"`); plain numbers are SI.

use crate::units::{Length, Pressure, Velocity};
use serde::Deserialize;
use std::path::Path;

pub const MINI: &str = include_str!("../../../scenarios/shear_mini.toml");
pub const PAPER: &str = include_str!("../../../scenarios/shear_paper.toml");

/// How the sand grains are represented (the paper's §4.4 comparison).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Variant {
    /// Rigid clumps of overlapping spheres from the grain shapes (the paper's model).
    Clumps,
    /// One sphere per grain, of the clump's volume.
    Spheres,
    /// Spheres of equal volume with rolling resistance (PFC rrlinear) on every contact involving
    /// sand; μr from `specimen.rolling_resistance` (default 0.05).
    SpheresRolling,
}

impl Variant {
    pub fn key(self) -> &'static str {
        match self {
            Variant::Clumps => "clumps",
            Variant::Spheres => "spheres",
            Variant::SpheresRolling => "spheres_rolling",
        }
    }
}

#[derive(Debug, Clone, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct BoxDef {
    /// Inner diameter of the shear rings.
    pub diameter: Length,
    /// Specimen height after compaction (the four layer targets are k/4 of it); the split plane
    /// is at half of it.
    pub height: Length,
}

#[derive(Debug, Clone, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct SpecimenDef {
    /// Rubber mass / total mass, 0 ≤ w < 1.
    pub rubber_fraction: f64,
    /// Target porosity: sets the solid volume inserted per layer, counted as `porosity_counts`
    /// says.
    pub porosity: f64,
    /// How solid volume is counted for the porosity target: `"pebbles"` (PFC's convention for
    /// clumps: the sum of the member-sphere volumes, overlaps counted as often as they occur —
    /// the convention under which the paper's 0.19 was reported, the default) or `"solid"` (the
    /// true volume of the union of each clump's spheres). Both porosities are reported.
    #[serde(default)]
    pub porosity_counts: PorosityCounts,
    #[serde(default = "four")]
    pub layers: u32,
    /// Equivalent-volume diameters of the grains, uniform by number in `[min, max]`.
    pub grain_size_min: Length,
    pub grain_size_max: Length,
    pub variant: Variant,
    /// μr of the rolling resistance (PFC rrlinear) on contacts involving sand. Switched on by this
    /// one line for any variant; `spheres_rolling` sets 0.05 when absent.
    #[serde(default)]
    pub rolling_resistance: Option<f64>,
}

/// See [`SpecimenDef::porosity_counts`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PorosityCounts {
    #[default]
    Pebbles,
    Solid,
}

fn four() -> u32 {
    4
}

#[derive(Debug, Clone, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct ShapesDef {
    /// Number of procedurally generated grain shapes (used when `stl` is empty).
    #[serde(default)]
    pub procedural: usize,
    #[serde(default)]
    pub seed: u64,
    /// STL files of grain surfaces (relative to the run file), used instead of procedural shapes.
    #[serde(default)]
    pub stl: Vec<String>,
    /// Metres per STL unit (STL has no units; 1e-3 for files in mm).
    #[serde(default = "milli")]
    pub stl_scale: f64,
    /// Bubble packing: smallest/largest sphere radius.
    pub ratio: f64,
    /// Bubble packing: smoothness angle in degrees (0–180).
    pub distance: f64,
}

fn table1() -> String {
    "table1".into()
}

fn milli() -> f64 {
    1e-3
}

#[derive(Debug, Clone, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct FibreSpec {
    pub length: Length,
    pub width: Length,
    #[serde(default = "seven")]
    pub spheres: u32,
}

fn seven() -> u32 {
    7
}

#[derive(Debug, Clone, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct LoadingDef {
    pub normal_stress: Pressure,
    /// Lateral speed of the lower ring.
    pub shear_velocity: Velocity,
    /// Shear strain (lateral displacement / diameter) at which the test stops.
    pub max_shear_strain: f64,
    /// Speed of the compaction plate during preparation.
    pub compaction_velocity: Velocity,
    /// The compaction plate stops pushing at this stress if the layer jams above its target height.
    pub compaction_stress_cap: Pressure,
}

#[derive(Debug, Clone, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct RunDef {
    #[serde(default)]
    pub seed: u64,
    /// Fraction of the critical time step.
    pub dt_safety: f64,
    /// Local damping ratio (Table 1: 0.7).
    pub damping: f64,
    /// Shear-strain interval between rows of `shear.csv`.
    pub record_every_strain: f64,
    /// VTK frames written during shearing (plus the prepared specimen).
    pub vtk_frames: usize,
    /// Shear steps between checkpoints (`checkpoint.bin` in the run folder, resumed with
    /// `sandrubber shear --resume DIR`); when not 0 the state is also saved after each compacted
    /// layer and at the start of the shear. 0: no checkpoints.
    #[serde(default)]
    pub checkpoint_every: u64,
    /// Mass scaling for quasi-static runs: densities × f (gravity ÷ f, weights unchanged), so
    /// the time step grows by √f and the run is √f times shorter, at the price of an inertial
    /// number √f times larger. 1 (the default): real masses.
    #[serde(default = "unit")]
    pub mass_scaling: f64,
    /// Verlet skin of consolidation and shear, as a fraction of the smallest sphere radius
    /// (pairs closer than `r1 + r2 + skin` are candidates; the lists are rebuilt when a sphere
    /// has moved half of it). A numerical setting: no result depends on it, bit for bit (a pair
    /// left out cannot touch before the next rebuild, and the sums run in partner order, not
    /// list order); only the wall time does (except under `run.dt_rule = "adaptive"`, whose
    /// compaction steps are set from the near lists' pairs at their builds). Default 0.2.
    #[serde(default = "default_skin")]
    pub skin: f64,
    /// The same while the layers are compacted, where the plate drives grains at up to the
    /// compaction speed and a narrow skin is used up in a dozen steps. Default 0.2; the paper
    /// preset sets 0.5: on its grains at a tenth of the paper volume (56,246 spheres) that
    /// compacted the four layers 1.45× faster than 0.2 (267 s against 388 s on 2 threads) with
    /// every output identical, while on the mini preset's grains of 7–8 spheres it was slower
    /// (median of 3 runs 55 s against 45 s; README §Benchmark).
    #[serde(default = "default_skin")]
    pub compaction_skin: f64,
    /// How the time step is set: `"bound"` (the default), `"contacts"` (from consolidation on)
    /// or `"adaptive"` (also during the compaction; see [`DtRule`]). A numerical setting that
    /// changes the results by the time-step error only (README §Direct shear, **Time-step
    /// rule**). Not written into a stored configuration when it is the default, so checkpoints
    /// and caches of earlier runs still match.
    #[serde(default, skip_serializing_if = "DtRule::is_bound")]
    pub dt_rule: DtRule,
}

/// How a shear run sets its time step (`run.dt_rule`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum DtRule {
    /// `run.dt_safety` × the a-priori bound of `specimen::critical_dt` (every member sphere of
    /// the smallest grain touching at once with its stiffest possible contact), for the whole run.
    #[default]
    Bound,
    /// The preparation as `Bound`; from consolidation on, `run.dt_safety` × the critical step of
    /// the contacts touching when consolidation starts (`engine::timestep`, the rule of PFC's
    /// automatic step and YADE's `GlobalStiffnessTimeStepper`), never below the bound's step;
    /// during the shear the step is checked against the contacts of the moment every
    /// [`DT_CHECK_STEPS`] steps and the largest ratio is reported.
    Contacts,
    /// As `Contacts` from consolidation on; while the layers are compacted the step is set
    /// again at every build of the near lists, to `run.dt_safety` × the critical step of every
    /// pair they hold (`engine::timestep::of_near`: no pair outside them can touch before their
    /// next build, so each step is stable by construction until then), never below the bound's
    /// step. The compaction's step caps become caps on simulated time, and its steps depend on
    /// the skins and the near lists' width (numerical settings otherwise without effect).
    Adaptive,
}

impl DtRule {
    /// True when the step from consolidation on comes from the contacts.
    pub fn from_contacts(&self) -> bool {
        !self.is_bound()
    }

    pub fn is_bound(&self) -> bool {
        *self == DtRule::Bound
    }

    /// The rule as it is written in a configuration.
    pub fn key(&self) -> &'static str {
        match self {
            DtRule::Bound => "bound",
            DtRule::Contacts => "contacts",
            DtRule::Adaptive => "adaptive",
        }
    }
}

/// Shear steps between two checks of the time step against the contacts of the moment
/// (`run.dt_rule = "contacts"`): a check costs about one step's pass over the pair lists.
pub const DT_CHECK_STEPS: u64 = 10_000;

fn unit() -> f64 {
    1.0
}

/// Default of both [`RunDef::skin`] and [`RunDef::compaction_skin`].
pub const SKIN: f64 = 0.2;

fn default_skin() -> f64 {
    SKIN
}

/// A direct-shear run.
#[derive(Debug, Clone, Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct ShearConfig {
    #[serde(default)]
    pub preset: Option<String>,
    /// A name for the run (folder names, plot titles).
    pub name: String,
    /// The material laws: `"table1"` (the built-in Table 1, the default) or a material file
    /// relative to the run file (e.g. `materials/case9_yade.toml`, the laws of cross-check case 9).
    #[serde(default = "table1")]
    pub materials: String,
    #[serde(rename = "box")]
    pub box_: BoxDef,
    pub specimen: SpecimenDef,
    pub shapes: ShapesDef,
    pub fibre: FibreSpec,
    pub loading: LoadingDef,
    pub run: RunDef,
    /// Candidate effects switched on, one line each (`rolling_resistance = 0.05`); see
    /// [`crate::physics::effects`]. Resolved into [`ShearConfig::active`] when read.
    #[serde(default)]
    pub effects: toml::Table,
    /// The model's own re-tunable parameters ([`crate::physics::effects::parameters`]), e.g.
    /// `sand_friction = 0.6`; applied before the effects.
    #[serde(default, skip_serializing_if = "toml::Table::is_empty")]
    pub parameters: toml::Table,
    /// The values of `parameters`, then the effects of `effects`, SI, in registry order.
    #[serde(skip)]
    pub active: Vec<crate::physics::effects::Active>,
}

/// A bad run file: which file, which field, what was expected.
#[derive(Debug, Clone, thiserror::Error)]
#[error("{file}: {field}: {message}")]
pub struct ShearConfigError {
    pub file: String,
    pub field: String,
    pub message: String,
}

fn err(file: &str, field: &str, message: impl Into<String>) -> ShearConfigError {
    ShearConfigError {
        file: file.into(),
        field: field.into(),
        message: message.into(),
    }
}

/// Overlays `top` on `base`, table by table.
fn merge(base: &mut toml::Table, top: toml::Table) {
    for (k, v) in top {
        match (base.get_mut(&k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(t)) => merge(b, t),
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
}

/// The text of a preset, by name.
pub fn preset_text(name: &str) -> Option<&'static str> {
    match name {
        "mini" => Some(MINI),
        "paper" => Some(PAPER),
        _ => None,
    }
}

/// Parses a run file's text (merged over its preset, if it names one) and validates it, with the
/// built-in effect registry.
pub fn from_str(text: &str, file: &str) -> Result<ShearConfig, ShearConfigError> {
    from_str_with(text, file, crate::physics::effects::builtin())
}

/// As [`from_str`], with the effects of `registry` allowed in `[effects]`.
pub fn from_str_with(
    text: &str,
    file: &str,
    registry: &[&'static crate::physics::effects::Effect],
) -> Result<ShearConfig, ShearConfigError> {
    let top: toml::Table = text.parse().map_err(|e: toml::de::Error| {
        let line = e
            .span()
            .map(|sp| text[..sp.start.min(text.len())].lines().count().max(1))
            .unwrap_or(0);
        err(
            file,
            &format!("line {line}"),
            format!("TOML syntax: {}", e.message().trim().replace('\n', "; ")),
        )
    })?;
    let mut table = match top.get("preset") {
        None => toml::Table::new(),
        Some(toml::Value::String(p)) => {
            let t = preset_text(p).ok_or_else(|| {
                err(
                    file,
                    "preset",
                    format!("expected \"mini\" or \"paper\", got \"{p}\""),
                )
            })?;
            t.parse().expect("built-in preset parses")
        }
        Some(v) => {
            return Err(err(
                file,
                "preset",
                format!("expected a string (\"mini\" or \"paper\"), got {v}"),
            ))
        }
    };
    merge(&mut table, top);
    // Deserialise from the merged text so an error has a position, from which the field path
    // (`[table]` and key) is recovered.
    let merged = toml::to_string(&table).expect("a TOML table serialises");
    let cfg: ShearConfig = toml::from_str(&merged).map_err(|e: toml::de::Error| {
        // A missing field is reported at the start of its table, not at a key.
        let field = match e.span() {
            Some(sp) if !e.message().starts_with("missing field") => field_at(&merged, sp.start),
            _ => "(tables)".into(),
        };
        err(file, &field, e.message().trim().replace('\n', "; "))
    })?;
    let mut cfg = cfg;
    cfg.resolve(registry)
        .map_err(|(field, m)| err(file, &field, m))?;
    validate(&cfg, file)?;
    Ok(cfg)
}

impl ShearConfig {
    /// Resolves `parameters` and `effects` into [`ShearConfig::active`] (parameters first):
    /// `Err((field, message))` for an unknown name or a bad value.
    pub fn resolve(
        &mut self,
        registry: &[&'static crate::physics::effects::Effect],
    ) -> Result<(), (String, String)> {
        use crate::physics::effects::{parameters::PARAMETERS, resolve};
        let mut active = resolve(&self.parameters, PARAMETERS)
            .map_err(|(f, m)| (f.replacen("effects.", "parameters.", 1), m))?;
        active.extend(resolve(&self.effects, registry)?);
        self.active = active;
        Ok(())
    }

    /// Switches effect `name` on with `value` (SI), replacing an earlier value of it; keeps
    /// registry order. A name of [`crate::physics::effects::parameters::PARAMETERS`] sets that
    /// model parameter instead.
    pub fn set_effect(
        &mut self,
        registry: &[&'static crate::physics::effects::Effect],
        name: &str,
        value: f64,
    ) -> Result<(), String> {
        use crate::physics::effects::parameters::PARAMETERS;
        let (e, table) = match PARAMETERS.iter().find(|e| e.name == name) {
            Some(e) => (e, &mut self.parameters),
            None => (
                registry.iter().find(|e| e.name == name).ok_or_else(|| {
                    let names: Vec<&str> = registry.iter().map(|e| e.name).collect();
                    format!(
                        "unknown effect '{name}'; expected one of: {}",
                        names.join(", ")
                    )
                })?,
                &mut self.effects,
            ),
        };
        e.parse(&value.to_string())
            .map_err(|m| format!("{name}: {m}"))?;
        table.insert(name.into(), toml::Value::Float(value));
        self.resolve(registry)
            .map_err(|(f, m)| format!("{f}: {m}"))?;
        Ok(())
    }

    /// The run with the grain-representation effects (angularity) applied to `specimen.variant`
    /// and `shapes.distance`; call before building the grain shapes.
    pub fn with_grain_effects(&self) -> ShearConfig {
        use crate::physics::effects::{apply_all, Grains, Model};
        let mut c = self.clone();
        let mut grains = Grains {
            clumps: c.specimen.variant == Variant::Clumps,
            distance: c.shapes.distance,
        };
        let mut scratch = crate::engine::world::MaterialTable {
            names: Vec::new(),
            density: Vec::new(),
            laws: Vec::new(),
        };
        let mut bond = crate::physics::bond::parallel_bond::BondParams::default();
        apply_all(
            &c.active,
            &mut Model {
                materials: &mut scratch,
                bond: &mut bond,
                grains: &mut grains,
                sand: 0,
                wall: 0,
            },
        );
        c.shapes.distance = grains.distance;
        c.specimen.variant = match (grains.clumps, c.specimen.variant) {
            (true, _) => Variant::Clumps,
            (false, Variant::Clumps) => Variant::Spheres,
            (false, v) => v,
        };
        c
    }
}

/// The `table.key` path of the line holding byte `offset` of a TOML text written by `toml`.
fn field_at(text: &str, offset: usize) -> String {
    let before = &text[..offset.min(text.len())];
    let section = before
        .lines()
        .rev()
        .find_map(|l| {
            let t = l.trim();
            (t.starts_with('[') && t.ends_with(']')).then(|| t.trim_matches(['[', ']']).to_string())
        })
        .unwrap_or_default();
    let line_start = before.rfind('\n').map(|k| k + 1).unwrap_or(0);
    let line_end = text[line_start..]
        .find('\n')
        .map(|k| line_start + k)
        .unwrap_or(text.len());
    let line = &text[line_start..line_end];
    let key = line.split('=').next().unwrap_or("").trim();
    match (section.is_empty(), key.is_empty() || key.starts_with('[')) {
        (true, true) => "(top level)".into(),
        (true, false) => key.into(),
        (false, true) => section,
        (false, false) => format!("{section}.{key}"),
    }
}

/// Reads a run file.
pub fn load(path: &Path) -> Result<ShearConfig, ShearConfigError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path)
        .map_err(|e| err(&file, "(file)", format!("cannot read: {e}")))?;
    if text.trim().is_empty() {
        return Err(err(
            &file,
            "(file)",
            "is empty; expected at least `preset = \"mini\"`",
        ));
    }
    from_str(&text, &file)
}

fn positive(x: f64) -> bool {
    x > 0.0 && x.is_finite()
}

/// Checks every field's range; the message names the field and what was expected.
pub fn validate(c: &ShearConfig, file: &str) -> Result<(), ShearConfigError> {
    let pos = |field: &str, v: f64, unit: &str| {
        if positive(v) {
            Ok(())
        } else {
            Err(err(
                file,
                field,
                format!("expected a finite value > 0 {unit}, got {v}"),
            ))
        }
    };
    pos("box.diameter", c.box_.diameter.0, "m")?;
    pos("box.height", c.box_.height.0, "m")?;
    let s = &c.specimen;
    if !(s.rubber_fraction >= 0.0 && s.rubber_fraction < 1.0) {
        return Err(err(
            file,
            "specimen.rubber_fraction",
            format!(
                "expected a mass fraction in [0, 1) (e.g. 0.1 for 10 %), got {}",
                s.rubber_fraction
            ),
        ));
    }
    if !(s.porosity > 0.0 && s.porosity < 1.0) {
        return Err(err(
            file,
            "specimen.porosity",
            format!("expected a value in (0, 1), got {}", s.porosity),
        ));
    }
    if s.layers == 0 || s.layers > 100 {
        return Err(err(
            file,
            "specimen.layers",
            format!("expected 1–100, got {}", s.layers),
        ));
    }
    pos("specimen.grain_size_min", s.grain_size_min.0, "m")?;
    pos("specimen.grain_size_max", s.grain_size_max.0, "m")?;
    if s.grain_size_max.0 < s.grain_size_min.0 {
        return Err(err(
            file,
            "specimen.grain_size_max",
            format!(
                "expected ≥ grain_size_min ({} m), got {} m",
                s.grain_size_min.0, s.grain_size_max.0
            ),
        ));
    }
    if s.grain_size_max.0 * 2.0 > c.box_.diameter.0 || s.grain_size_max.0 > c.box_.height.0 {
        return Err(err(
            file,
            "specimen.grain_size_max",
            format!(
                "grains of {:.3} mm leave no room in a box of {:.3} × {:.3} mm (diameter at least twice, height at least once the largest grain)",
                s.grain_size_max.0 * 1e3,
                c.box_.diameter.0 * 1e3,
                c.box_.height.0 * 1e3
            ),
        ));
    }
    if let Some(mu) = s.rolling_resistance {
        if !(mu >= 0.0 && mu.is_finite()) {
            return Err(err(
                file,
                "specimen.rolling_resistance",
                format!("expected a finite μr ≥ 0, got {mu}"),
            ));
        }
    }
    let sh = &c.shapes;
    if sh.stl.is_empty() && sh.procedural == 0 {
        // Spheres of equal volume need the grain shapes too (their volumes).
        return Err(err(
            file,
            "shapes",
            "expected `procedural = N` (N ≥ 1) or `stl = [...]` grain shapes",
        ));
    }
    if !(sh.ratio > 0.0 && sh.ratio <= 1.0) {
        return Err(err(
            file,
            "shapes.ratio",
            format!("expected a value in (0, 1], got {}", sh.ratio),
        ));
    }
    if !(sh.distance > 0.0 && sh.distance < 180.0) {
        return Err(err(
            file,
            "shapes.distance",
            format!("expected an angle in (0, 180) degrees, got {}", sh.distance),
        ));
    }
    pos("shapes.stl_scale", sh.stl_scale, "m per file unit")?;
    let f = &c.fibre;
    pos("fibre.width", f.width.0, "m")?;
    if !(f.length.0 > f.width.0 && f.length.0.is_finite()) {
        return Err(err(
            file,
            "fibre.length",
            format!(
                "expected more than the width {} m, got {}",
                f.width.0, f.length.0
            ),
        ));
    }
    if f.spheres < 2 {
        return Err(err(
            file,
            "fibre.spheres",
            format!("expected ≥ 2, got {}", f.spheres),
        ));
    }
    if f.length.0 > c.box_.diameter.0 {
        return Err(err(
            file,
            "fibre.length",
            "a fibre longer than the box diameter cannot be placed",
        ));
    }
    let l = &c.loading;
    pos("loading.normal_stress", l.normal_stress.0, "Pa")?;
    pos("loading.shear_velocity", l.shear_velocity.0, "m/s")?;
    if !(l.max_shear_strain > 0.0 && l.max_shear_strain <= 0.5) {
        return Err(err(
            file,
            "loading.max_shear_strain",
            format!("expected a strain in (0, 0.5], got {}", l.max_shear_strain),
        ));
    }
    pos(
        "loading.compaction_velocity",
        l.compaction_velocity.0,
        "m/s",
    )?;
    pos(
        "loading.compaction_stress_cap",
        l.compaction_stress_cap.0,
        "Pa",
    )?;
    let r = &c.run;
    if !(r.mass_scaling >= 1.0 && r.mass_scaling <= 1e4) {
        return Err(err(
            file,
            "run.mass_scaling",
            format!(
                "expected a density factor in [1, 1e4] (1: real masses; 100 makes the time step 10 times longer), got {}",
                r.mass_scaling
            ),
        ));
    }
    for (field, v) in [
        ("run.skin", r.skin),
        ("run.compaction_skin", r.compaction_skin),
    ] {
        // Above a few radii the lists hold most of a clump's neighbourhood and cost memory
        // for no gain; 0 would rebuild them every step.
        if !(v > 0.0 && v <= 4.0) {
            return Err(err(
                file,
                field,
                format!(
                    "expected a Verlet skin as a fraction of the smallest sphere radius in (0, 4] (a numerical setting: results do not depend on it, only the speed), got {v}"
                ),
            ));
        }
    }
    if !(r.dt_safety > 0.0 && r.dt_safety <= 1.0) {
        return Err(err(
            file,
            "run.dt_safety",
            format!(
                "expected a fraction of the critical step in (0, 1], got {}",
                r.dt_safety
            ),
        ));
    }
    if !(r.damping >= 0.0 && r.damping < 1.0) {
        return Err(err(
            file,
            "run.damping",
            format!(
                "expected a local damping ratio in [0, 1), got {}",
                r.damping
            ),
        ));
    }
    if !(r.record_every_strain > 0.0 && r.record_every_strain < l.max_shear_strain) {
        return Err(err(
            file,
            "run.record_every_strain",
            format!(
                "expected a strain interval in (0, max_shear_strain = {}), got {}",
                l.max_shear_strain, r.record_every_strain
            ),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The skins each preset runs with, and a run file's own value over the preset's.
    #[test]
    fn presets_set_their_skins_and_a_run_file_overrides_them() {
        let mini = from_str("preset = \"mini\"\n", "mini.toml").unwrap();
        assert_eq!((mini.run.skin, mini.run.compaction_skin), (SKIN, SKIN));
        let paper = from_str("preset = \"paper\"\n", "paper.toml").unwrap();
        assert_eq!((paper.run.skin, paper.run.compaction_skin), (SKIN, 0.5));
        let own = from_str(
            "preset = \"paper\"\n[run]\ncompaction_skin = 0.3\nskin = 0.25\n",
            "own.toml",
        )
        .unwrap();
        assert_eq!((own.run.skin, own.run.compaction_skin), (0.25, 0.3));
    }
}

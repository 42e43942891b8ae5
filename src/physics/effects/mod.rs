//! The effect catalog: candidate physical effects a model may lack, each one file with its
//! parameter, range and default, switched on by one line of a direct-shear run file:
//!
//! ```toml
//! [effects]
//! rolling_resistance = 0.05
//! cohesion = "20 kPa"
//! ```
//!
//! An effect is a [`Effect`] value: what it changes in the model ([`Model`]: the material pair
//! laws, the fibre bond, the grain representation) for a given parameter value. The physics it
//! switches on lives in the law files (`src/physics/contact/`, `src/physics/bond/`); the effect
//! file only says where and how much. [`builtin`] is the registry; `sandrubber effects` prints it.
//!
//! Adding an effect of one's own: write `src/physics/effects/my_effect.rs` with a
//! `pub const EFFECT: Effect = Effect { … }` and add the line `&my_effect::EFFECT,` to
//! [`BUILTIN`] (and `pub mod my_effect;` above it). A program linking the library can instead
//! pass its own registry (`builtin()` plus its effect) to
//! [`crate::scenario::shear::config::from_str_with`].

pub mod bond_breakage;
pub mod cohesion;
pub mod fibre_bending;
pub mod hertz_mindlin;
pub mod parameters;
pub mod rolling_resistance;
pub mod sand_angularity;
pub mod viscous_damping;

use crate::engine::world::MaterialTable;
use crate::physics::bond::parallel_bond::BondParams;
use crate::physics::contact::PairLaw;
use crate::units::Dim;

/// How the sand grains are represented, as far as effects may change it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Grains {
    /// Rigid clumps from the grain shapes (else one sphere of equal volume per grain).
    pub clumps: bool,
    /// Bubble-packing smoothness angle (degrees) of the clumps.
    pub distance: f64,
}

/// The parts of a model an effect may change.
pub struct Model<'a> {
    /// Contact laws of every material pair (the run's laws, before friction is switched off for
    /// the assembly).
    pub materials: &'a mut MaterialTable,
    /// The parallel bond of the rubber fibres.
    pub bond: &'a mut BondParams,
    pub grains: &'a mut Grains,
    /// Material indices of sand and of the walls.
    pub sand: u16,
    pub wall: u16,
}

impl Model<'_> {
    /// Applies `f` to the law of every pair `(a, b)` (each unordered pair once, both entries of
    /// the symmetric table) for which `which(a, b)` holds.
    pub fn for_pairs(&mut self, which: impl Fn(u16, u16) -> bool, f: impl Fn(&mut PairLaw)) {
        let n = self.materials.len();
        for a in 0..n {
            for b in 0..n {
                if which(a as u16, b as u16) {
                    if let Some(l) = self.materials.laws[a * n + b].as_mut() {
                        f(l);
                    }
                }
            }
        }
    }

    /// Pairs that involve sand.
    pub fn sand_pairs(&self) -> impl Fn(u16, u16) -> bool {
        let s = self.sand;
        move |a, b| a == s || b == s
    }

    /// Pairs of two particles (no wall).
    pub fn particle_pairs(&self) -> impl Fn(u16, u16) -> bool {
        let w = self.wall;
        move |a, b| a != w && b != w
    }
}

/// One candidate effect.
#[derive(Debug)]
pub struct Effect {
    /// Key of the config line (`[effects] <name> = value`).
    pub name: &'static str,
    /// What the parameter is.
    pub parameter: &'static str,
    /// Its dimension (`None`: a pure number); the config value may carry a unit of it.
    pub dim: Option<Dim>,
    /// Admissible range, SI.
    pub range: (f64, f64),
    /// A typical value, SI (where a calibration starts).
    pub default: f64,
    /// Whether the parameter is best searched on a log scale (spans decades).
    pub log_scale: bool,
    /// The file with the physics it switches on.
    pub physics: &'static str,
    /// One line: what the effect does and where.
    pub summary: &'static str,
    /// Changes the model for parameter value `v` (SI).
    pub apply: fn(&mut Model, f64),
}

/// The built-in registry.
pub const BUILTIN: &[&Effect] = &[
    &rolling_resistance::EFFECT,
    &sand_angularity::EFFECT,
    &fibre_bending::EFFECT,
    &viscous_damping::EFFECT,
    &hertz_mindlin::EFFECT,
    &cohesion::EFFECT,
    &bond_breakage::EFFECT,
];

/// The built-in registry as a slice.
pub fn builtin() -> &'static [&'static Effect] {
    BUILTIN
}

/// An effect switched on with a value.
#[derive(Debug, Clone, Copy)]
pub struct Active {
    pub effect: &'static Effect,
    pub value: f64,
}

impl Effect {
    /// Parses a value (a number in SI, or a string with a unit of the effect's dimension) and
    /// checks the range.
    pub fn value(&self, v: &toml::Value) -> Result<f64, String> {
        let x = match (v, self.dim) {
            (toml::Value::Float(x), _) => *x,
            (toml::Value::Integer(i), _) => *i as f64,
            (toml::Value::String(s), Some(d)) => crate::units::parse(s, d)?,
            (toml::Value::String(s), None) => s
                .trim()
                .parse()
                .map_err(|_| format!("expected a number, got '{s}'"))?,
            (v, _) => {
                return Err(format!(
                    "expected a number or a string with a unit, got {v}"
                ))
            }
        };
        self.check(x)
    }

    /// Parses `text` as [`Effect::value`] does.
    pub fn parse(&self, text: &str) -> Result<f64, String> {
        let t = text.trim();
        match t.parse::<f64>() {
            Ok(x) => self.check(x),
            Err(_) => self.value(&toml::Value::String(t.into())),
        }
    }

    fn check(&self, x: f64) -> Result<f64, String> {
        let (lo, hi) = self.range;
        if x.is_finite() && x >= lo && x <= hi {
            Ok(x)
        } else {
            Err(format!(
                "expected {} in [{lo}, {hi}] {}, got {x}",
                self.parameter,
                self.unit()
            ))
        }
    }

    /// The SI unit of the parameter ("" for a pure number).
    pub fn unit(&self) -> &'static str {
        self.dim.map(|d| d.si()).unwrap_or("")
    }
}

/// Resolves an `[effects]` table against a registry: `Err((field, message))` for an unknown name
/// or a bad value. Order follows the registry, so the result does not depend on the file's order.
pub fn resolve(
    table: &toml::Table,
    registry: &[&'static Effect],
) -> Result<Vec<Active>, (String, String)> {
    for k in table.keys() {
        if !registry.iter().any(|e| e.name == k) {
            let names: Vec<&str> = registry.iter().map(|e| e.name).collect();
            return Err((
                format!("effects.{k}"),
                format!("unknown effect; expected one of: {}", names.join(", ")),
            ));
        }
    }
    let mut out = Vec::new();
    for &e in registry {
        if let Some(v) = table.get(e.name) {
            let value = e.value(v).map_err(|m| (format!("effects.{}", e.name), m))?;
            out.push(Active { effect: e, value });
        }
    }
    Ok(out)
}

/// Applies the active effects in order.
pub fn apply_all(active: &[Active], model: &mut Model) {
    for a in active {
        (a.effect.apply)(model, a.value);
    }
}

/// The registry as a table (what `sandrubber effects` prints).
pub fn table(registry: &[&Effect]) -> String {
    let mut s = format!(
        "{:<20} {:<44} {:>22} {:>10}  {}\n",
        "effect", "parameter", "range", "default", "physics"
    );
    for e in registry {
        let u = e.unit();
        s.push_str(&format!(
            "{:<20} {:<44} {:>22} {:>10}  {}\n",
            e.name,
            format!(
                "{}{}",
                e.parameter,
                if u.is_empty() {
                    String::new()
                } else {
                    format!(" ({u})")
                }
            ),
            format!("{:.3e}–{:.3e}", e.range.0, e.range.1),
            format!("{:.3e}", e.default),
            e.physics
        ));
        s.push_str(&format!("{:<20} {}\n", "", e.summary));
    }
    s.push_str("\nswitch one on in a direct-shear run file with one line, e.g.\n[effects]\n");
    for e in registry.iter().take(2) {
        s.push_str(&format!("{} = {}\n", e.name, e.default));
    }
    s
}

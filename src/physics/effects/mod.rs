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
pub mod wall_friction;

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
    /// The value at which the effect is absent (see [`Off`]): where a diagnosis measures its
    /// amount from.
    pub off: Off,
    /// The file with the physics it switches on.
    pub physics: &'static str,
    /// One line: what the effect does and where.
    pub summary: &'static str,
    /// Changes the model for parameter value `v` (SI).
    pub apply: fn(&mut Model, f64),
}

/// Where an effect is absent: the parameter value that leaves the model as it is. A diagnosis
/// measures an effect's *amount* from there ([`Axis`]), so it must know it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Off {
    /// At 0: a coefficient or a stress switched on from nothing (rolling friction, cohesion).
    Zero,
    /// At this value: a factor (1 for a multiplier).
    At(f64),
    /// At +∞: a strength; the effect grows with 1/value (bond breakage).
    Infinity,
    /// No value: the effect replaces a law (Hertz–Mindlin for the linear law), so its amount is
    /// not defined and a diagnosis cannot probe it.
    Replaces,
}

impl Off {
    /// The off value as printed.
    pub fn label(&self) -> String {
        match self {
            Off::Zero => "0".into(),
            Off::At(a) => format!("{a}"),
            Off::Infinity => "∞".into(),
            Off::Replaces => "(replaces)".into(),
        }
    }
}

/// An effect's amount axis through its off (amount 0) and a probe value (amount 1): linear in
/// the value for [`Off::Zero`] and [`Off::At`], in its inverse for [`Off::Infinity`]. Amounts
/// are positive on the probe's side of the off.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Axis {
    pub off: Off,
    pub probe: f64,
}

impl Axis {
    /// The amount at value `v`.
    pub fn amount(&self, v: f64) -> f64 {
        match self.off {
            Off::Zero => v / self.probe,
            Off::At(a) => (v - a) / (self.probe - a),
            Off::Infinity => self.probe / v,
            Off::Replaces => f64::NAN,
        }
    }

    /// The value at amount `x` (+∞ at amount 0 for [`Off::Infinity`]: the effect is off).
    pub fn value(&self, x: f64) -> f64 {
        match self.off {
            Off::Zero => x * self.probe,
            Off::At(a) => a + x * (self.probe - a),
            Off::Infinity => self.probe / x,
            Off::Replaces => f64::NAN,
        }
    }

    /// |d value / d amount| at amount `x` (to carry an amount's sd over to the value).
    pub fn slope(&self, x: f64) -> f64 {
        match self.off {
            Off::Zero => self.probe.abs(),
            Off::At(a) => (self.probe - a).abs(),
            Off::Infinity => self.probe / (x * x),
            Off::Replaces => f64::NAN,
        }
    }

    /// The largest amount the effect's range allows on the probe's side.
    pub fn reach(&self, range: (f64, f64)) -> f64 {
        self.amount(range.0).max(self.amount(range.1))
    }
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
    &wall_friction::EFFECT,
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

    /// The amount axis through this effect's off and `probe`; an error when the effect has no
    /// off value or the probe is at (or beyond the range from) it.
    pub fn axis(&self, probe: f64) -> Result<Axis, String> {
        let at = match self.off {
            Off::Replaces => {
                return Err(format!(
                    "{} replaces a law and has no value that switches it off, so its amount cannot be probed",
                    self.name
                ))
            }
            Off::Zero => probe == 0.0,
            Off::At(a) => probe == a,
            Off::Infinity => false,
        };
        let axis = Axis {
            off: self.off,
            probe,
        };
        let reach = axis.reach(self.range);
        if at || !probe.is_finite() || reach.is_nan() || reach <= 0.0 {
            return Err(format!(
                "expected a probe of {} different from its off ({}) and within [{}, {}], got {probe}",
                self.name,
                self.off.label(),
                self.range.0,
                self.range.1
            ));
        }
        Ok(axis)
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
        "{:<20} {:<44} {:>22} {:>10} {:>10}  {}\n",
        "effect", "parameter", "range", "default", "off at", "physics"
    );
    for e in registry {
        let u = e.unit();
        let off = e.off.label();
        s.push_str(&format!(
            "{:<20} {:<44} {:>22} {:>10} {:>10}  {}\n",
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
            off,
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Amounts and values invert each other (to float rounding, 1e-12 relative), the lower
    /// probe of a strength is three times its probe, and the reach follows the range.
    #[test]
    fn amount_axes_invert_and_reach_the_range() {
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * b.abs().max(1e-300);
        for (e, probe) in [
            (&rolling_resistance::EFFECT, 0.2),
            (&fibre_bending::EFFECT, 3.0),
            (&fibre_bending::EFFECT, 0.5),
            (&bond_breakage::EFFECT, 1e5),
        ] {
            let ax = e.axis(probe).unwrap();
            assert!(close(ax.amount(probe), 1.0), "{}", e.name);
            for x in [0.25, 1.0 / 3.0, 1.0, 2.5] {
                assert!(close(ax.amount(ax.value(x)), x), "{} at {x}", e.name);
            }
            assert!(ax.reach(e.range) >= 1.0, "{}", e.name);
        }
        let bb = bond_breakage::EFFECT.axis(1e5).unwrap();
        assert!(close(bb.value(1.0 / 3.0), 3e5));
        assert!(close(bb.reach(bond_breakage::EFFECT.range), 100.0));
        assert_eq!(bb.value(0.0), f64::INFINITY);
        // Softer fibres: the amount grows towards the bottom of the range.
        let soft = fibre_bending::EFFECT.axis(0.5).unwrap();
        assert!(close(soft.reach(fibre_bending::EFFECT.range), 1.6));
        assert!(close(soft.value(1.0 / 3.0), 1.0 - 0.5 / 3.0));
    }

    #[test]
    fn an_effect_without_an_off_or_a_probe_at_it_is_refused() {
        let e = hertz_mindlin::EFFECT.axis(3e9).unwrap_err();
        assert!(e.contains("hertz_mindlin") && e.contains("off"), "{e}");
        let e = fibre_bending::EFFECT.axis(1.0).unwrap_err();
        assert!(e.contains("fibre_bending") && e.contains("got 1"), "{e}");
        assert!(rolling_resistance::EFFECT.axis(0.0).is_err());
        assert!(cohesion::EFFECT.axis(f64::NAN).is_err());
    }
}

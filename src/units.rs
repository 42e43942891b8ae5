//! Quantities with units at the edge of the code. A scenario value may be a plain number (SI) or
//! a string `"<number> <unit>"`, e.g. `"0.5 mm"`, `"2.19 MPa"`, `"100 kPa"`. Everything is
//! converted to SI when the file is read; the engine sees SI only.

use serde::de::{self, Deserializer, Visitor};
use serde::Deserialize;
use std::fmt;

/// Physical dimension of a scenario field, with the units it accepts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dim {
    Length,
    Pressure,
    Density,
    Time,
    Velocity,
    Force,
    Acceleration,
    Stiffness,
    Mass,
    Area,
}

impl Dim {
    fn units(self) -> &'static [(&'static str, f64)] {
        match self {
            Dim::Length => &[
                ("m", 1.0),
                ("mm", 1e-3),
                ("um", 1e-6),
                ("µm", 1e-6),
                ("cm", 1e-2),
            ],
            Dim::Pressure => &[("Pa", 1.0), ("kPa", 1e3), ("MPa", 1e6), ("GPa", 1e9)],
            Dim::Density => &[
                ("kg/m3", 1.0),
                ("kg/m^3", 1.0),
                ("g/cm3", 1e3),
                ("g/cm^3", 1e3),
            ],
            Dim::Time => &[
                ("s", 1.0),
                ("ms", 1e-3),
                ("us", 1e-6),
                ("µs", 1e-6),
                ("min", 60.0),
            ],
            Dim::Velocity => &[("m/s", 1.0), ("mm/s", 1e-3), ("mm/min", 1e-3 / 60.0)],
            Dim::Force => &[("N", 1.0), ("kN", 1e3), ("mN", 1e-3)],
            Dim::Acceleration => &[("m/s2", 1.0), ("m/s^2", 1.0)],
            Dim::Stiffness => &[("N/m", 1.0), ("kN/m", 1e3), ("N/mm", 1e3)],
            Dim::Mass => &[("kg", 1.0), ("g", 1e-3)],
            Dim::Area => &[
                ("m2", 1.0),
                ("m^2", 1.0),
                ("mm2", 1e-6),
                ("mm^2", 1e-6),
                ("cm2", 1e-4),
            ],
        }
    }
    pub fn si(self) -> &'static str {
        self.units()[0].0
    }
}

/// The unit names accepted for `dim` (the SI unit first).
pub fn units_of(dim: Dim) -> Vec<&'static str> {
    dim.units().iter().map(|(u, _)| *u).collect()
}

/// Parses `"<number> <unit>"` (or a bare number, taken as SI) for dimension `dim`.
pub fn parse(text: &str, dim: Dim) -> Result<f64, String> {
    let t = text.trim();
    // The number is the longest prefix that parses as one, so "100kPa", "100 kPa" and "1e5"
    // all read; the rest, trimmed, is the unit.
    let split = (1..=t.len())
        .rev()
        .filter(|&k| t.is_char_boundary(k))
        .find(|&k| t[..k].parse::<f64>().is_ok())
        .map(|k| (&t[..k], t[k..].trim()))
        .ok_or_else(|| format!("'{text}' is not a number followed by a unit"))?;
    let value: f64 = split.0.parse().expect("prefix parsed above");
    let factor = if split.1.is_empty() {
        1.0
    } else {
        dim.units()
            .iter()
            .find(|(u, _)| *u == split.1)
            .map(|(_, f)| *f)
            .ok_or_else(|| {
                let known: Vec<&str> = dim.units().iter().map(|(u, _)| *u).collect();
                format!(
                    "unknown unit '{}' in '{text}' (expected one of: {})",
                    split.1,
                    known.join(", ")
                )
            })?
    };
    let v = value * factor;
    if !v.is_finite() {
        return Err(format!("'{text}' is not a finite number"));
    }
    Ok(v)
}

macro_rules! quantity {
    ($name:ident, $dim:expr, $doc:literal) => {
        #[doc = $doc]
        #[derive(Debug, Clone, Copy, PartialEq, PartialOrd, Default, serde::Serialize)]
        #[serde(transparent)]
        pub struct $name(pub f64);
        impl<'de> Deserialize<'de> for $name {
            fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
                d.deserialize_any(QVisitor($dim)).map($name)
            }
        }
    };
}

struct QVisitor(Dim);

impl Visitor<'_> for QVisitor {
    type Value = f64;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        write!(
            f,
            "a number in {} or a string like \"1.5 {}\"",
            self.0.si(),
            self.0.units().get(1).map(|u| u.0).unwrap_or(self.0.si())
        )
    }
    fn visit_f64<E: de::Error>(self, v: f64) -> Result<f64, E> {
        if v.is_finite() {
            Ok(v)
        } else {
            Err(E::custom(format!("{v} is not a finite number")))
        }
    }
    fn visit_i64<E: de::Error>(self, v: i64) -> Result<f64, E> {
        Ok(v as f64)
    }
    fn visit_u64<E: de::Error>(self, v: u64) -> Result<f64, E> {
        Ok(v as f64)
    }
    fn visit_str<E: de::Error>(self, v: &str) -> Result<f64, E> {
        parse(v, self.0).map_err(E::custom)
    }
}

quantity!(Length, Dim::Length, "A length (m).");
quantity!(Pressure, Dim::Pressure, "A pressure or modulus (Pa).");
quantity!(Density, Dim::Density, "A density (kg/m³).");
quantity!(Time, Dim::Time, "A time (s).");
quantity!(Velocity, Dim::Velocity, "A speed (m/s).");
quantity!(Force, Dim::Force, "A force (N).");
quantity!(Stiffness, Dim::Stiffness, "A stiffness (N/m).");
quantity!(Area, Dim::Area, "An area (m²).");
quantity!(Acceleration, Dim::Acceleration, "An acceleration (m/s²).");

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn units_convert() {
        assert_eq!(parse("0.5 mm", Dim::Length).unwrap(), 0.5e-3);
        assert_eq!(parse("2.19 MPa", Dim::Pressure).unwrap(), 2.19e6);
        assert_eq!(parse("3", Dim::Pressure).unwrap(), 3.0);
        assert!((parse("0.8 mm/min", Dim::Velocity).unwrap() - 0.8e-3 / 60.0).abs() < 1e-18);
        let e = parse("2 Mpa", Dim::Pressure).unwrap_err();
        assert!(e.contains("unknown unit 'Mpa'") && e.contains("MPa"), "{e}");
        assert!(parse("abc mm", Dim::Length).is_err());
        // No space between number and unit, exponents, signs.
        assert_eq!(parse("100kPa", Dim::Pressure).unwrap(), 1e5);
        assert_eq!(parse("1e5", Dim::Pressure).unwrap(), 1e5);
        assert_eq!(parse("2e-3 m", Dim::Length).unwrap(), 2e-3);
        assert_eq!(parse("1.5mm", Dim::Length).unwrap(), 1.5e-3);
        assert_eq!(parse("-5 kPa", Dim::Pressure).unwrap(), -5e3);
        assert!(parse("nan kPa", Dim::Pressure)
            .unwrap_err()
            .contains("finite"));
        assert!(parse("", Dim::Pressure).is_err());
        assert!(parse("µm", Dim::Length).is_err());
    }
}

/// `deserialize_with` helpers for plain `f64` fields of engine types that accept units.
pub mod with {
    use super::*;
    macro_rules! de_fn {
        ($fname:ident, $q:ident) => {
            pub fn $fname<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
                $q::deserialize(d).map(|q| q.0)
            }
        };
    }
    de_fn!(pressure, Pressure);
    de_fn!(stiffness, Stiffness);
    de_fn!(length, Length);
}

//! Laboratory measurements: a CSV of one test as a lab records it plus a TOML manifest that says
//! what the test was, under which conditions, which column holds what in which unit, and how noisy
//! it is. Everything is converted to SI here; the rest of the code sees SI only.
//!
//! ```toml
//! test = "direct_shear"              # or "fibre_tension"
//! data = "test.csv"                  # relative to the manifest
//! replicates = ["rep2.csv"]          # optional: further runs of the same test, same columns
//!
//! [conditions]                       # direct shear (all required)
//! normal_stress = "100 kPa"
//! rubber_fraction = 0.1              # by mass, in [0, 1)
//! porosity = 0.19
//! box_diameter = "70 mm"
//! box_height = "20 mm"
//! grain_size_min = "0.9 mm"
//! grain_size_max = "2.1 mm"
//! shear_rate = "0.8 mm/min"
//!
//! [columns]
//! horizontal_displacement = { column = "dh", unit = "mm" }
//! shear = { column = "tau", unit = "kPa" }            # a stress (kPa, Pa, MPa) or a force (N, kN)
//! vertical_displacement = { column = "dv", unit = "mm" }
//! normal_stress = { column = "sn", unit = "kPa" }      # optional
//! area_corrected = false             # is the shear stress divided by the overlap area?
//! vertical_positive = "dilation"     # or "compression": the sign of the vertical column
//!
//! [noise]                            # one standard deviation; required without replicates
//! shear_stress = "2 kPa"
//! vertical_displacement = "0.01 mm"
//! ```
//!
//! A fibre tension test has `[conditions] fibre_length, fibre_width` and the columns
//! `elongation` and `force`, with `[noise] force`.
//!
//! Every error names the file, the line or field, and what was expected.

use crate::units::{parse, Dim};
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// What kind of test a measurement is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum TestKind {
    DirectShear,
    FibreTension,
}

/// A bad measurement: file, place (line, column or manifest field) and what was expected.
#[derive(Debug, Clone, thiserror::Error)]
#[error("{file}: {place}: {message}")]
pub struct MeasurementError {
    pub file: String,
    pub place: String,
    pub message: String,
}

fn err(file: &Path, place: impl Into<String>, message: impl Into<String>) -> MeasurementError {
    MeasurementError {
        file: file.display().to_string(),
        place: place.into(),
        message: message.into(),
    }
}

/// Conditions of a direct-shear test, SI.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ShearConditions {
    pub normal_stress: f64,
    pub rubber_fraction: f64,
    pub porosity: f64,
    pub box_diameter: f64,
    pub box_height: f64,
    pub grain_size_min: f64,
    pub grain_size_max: f64,
    pub shear_rate: f64,
}

/// One recorded direct-shear curve, SI, dilation positive.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize)]
pub struct ShearCurve {
    /// Horizontal displacement (m), strictly increasing.
    pub dh: Vec<f64>,
    /// Shear stress (Pa), nominal or area-corrected as [`Measurement::area_corrected`] says.
    pub tau: Vec<f64>,
    /// Vertical displacement of the top (m), dilation positive.
    pub dv: Vec<f64>,
    /// Normal stress (Pa) if recorded.
    pub sigma_n: Option<Vec<f64>>,
}

/// One fibre tension curve, SI.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize)]
pub struct TensionCurve {
    pub elongation: Vec<f64>,
    pub force: Vec<f64>,
}

/// The measured data of a test.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub enum Data {
    DirectShear {
        conditions: ShearConditions,
        curves: Vec<ShearCurve>,
    },
    FibreTension {
        fibre_length: f64,
        fibre_width: f64,
        curves: Vec<TensionCurve>,
    },
}

/// One standard deviation of the measurement, SI (Pa and m for shear; N for tension).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct Noise {
    pub shear_stress: f64,
    pub vertical_displacement: f64,
    pub force: f64,
}

/// A measurement read from its manifest.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Measurement {
    pub manifest: PathBuf,
    pub kind: TestKind,
    pub data: Data,
    /// Shear stress divided by the overlap area of the two rings instead of the nominal area.
    pub area_corrected: bool,
    /// The stated noise (zero where not stated; then the replicates give it).
    pub noise: Noise,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Manifest {
    test: TestKind,
    data: String,
    #[serde(default)]
    replicates: Vec<String>,
    conditions: toml::Table,
    columns: Columns,
    #[serde(default)]
    noise: toml::Table,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Columns {
    horizontal_displacement: Option<Col>,
    shear: Option<Col>,
    vertical_displacement: Option<Col>,
    normal_stress: Option<Col>,
    elongation: Option<Col>,
    force: Option<Col>,
    #[serde(default)]
    area_corrected: bool,
    #[serde(default)]
    vertical_positive: Option<VerticalSign>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct Col {
    column: String,
    unit: String,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
enum VerticalSign {
    Dilation,
    Compression,
}

/// A quantity of the manifest: a bare number (SI) or a string with a unit.
fn quantity(
    file: &Path,
    t: &toml::Table,
    table: &str,
    key: &str,
    dim: Dim,
) -> Result<f64, MeasurementError> {
    let field = format!("{table}.{key}");
    let v = match t.get(key) {
        None => {
            return Err(err(
                file,
                &field,
                format!("missing; expected a value in {}", dim.si()),
            ))
        }
        Some(toml::Value::Float(x)) => *x,
        Some(toml::Value::Integer(i)) => *i as f64,
        Some(toml::Value::String(s)) => parse(s, dim).map_err(|e| err(file, &field, e))?,
        Some(v) => {
            return Err(err(
                file,
                &field,
                format!("expected a number or a string with a unit, got {v}"),
            ))
        }
    };
    if !v.is_finite() {
        return Err(err(
            file,
            &field,
            format!("expected a finite number, got {v}"),
        ));
    }
    Ok(v)
}

fn number(file: &Path, t: &toml::Table, table: &str, key: &str) -> Result<f64, MeasurementError> {
    let field = format!("{table}.{key}");
    match t.get(key) {
        None => Err(err(file, &field, "missing; expected a number")),
        Some(toml::Value::Float(x)) if x.is_finite() => Ok(*x),
        Some(toml::Value::Integer(i)) => Ok(*i as f64),
        Some(v) => Err(err(
            file,
            &field,
            format!("expected a finite number, got {v}"),
        )),
    }
}

fn no_extra(
    file: &Path,
    t: &toml::Table,
    table: &str,
    known: &[&str],
) -> Result<(), MeasurementError> {
    for k in t.keys() {
        if !known.contains(&k.as_str()) {
            return Err(err(
                file,
                format!("{table}.{k}"),
                format!("unknown field; expected one of: {}", known.join(", ")),
            ));
        }
    }
    Ok(())
}

/// Factor from the column's unit to SI; the shear column may be a stress or a force.
fn unit_factor(
    file: &Path,
    field: &str,
    unit: &str,
    dims: &[Dim],
) -> Result<(f64, Dim), MeasurementError> {
    for &d in dims {
        if let Ok(f) = parse(&format!("1 {unit}"), d) {
            return Ok((f, d));
        }
    }
    let mut known = Vec::new();
    for &d in dims {
        known.push(crate::units::units_of(d).join(", "));
    }
    Err(err(
        file,
        format!("{field}.unit"),
        format!(
            "unknown unit '{unit}'; expected one of: {}",
            known.join(", ")
        ),
    ))
}

/// The columns of a CSV file by header name, as numbers; rows with line numbers for errors.
fn read_csv(path: &Path, wanted: &[(&str, &str)]) -> Result<Vec<Vec<f64>>, MeasurementError> {
    let bytes =
        std::fs::read(path).map_err(|e| err(path, "(file)", format!("cannot read: {e}")))?;
    if bytes.iter().all(|b| b.is_ascii_whitespace()) {
        return Err(err(
            path,
            "(file)",
            "is empty; expected a header line and data rows",
        ));
    }
    let mut rdr = csv::ReaderBuilder::new()
        .comment(Some(b'#'))
        .trim(csv::Trim::All)
        .from_reader(bytes.as_slice());
    let headers = rdr
        .headers()
        .map_err(|e| err(path, "line 1", format!("cannot read the header: {e}")))?
        .clone();
    let mut idx = Vec::new();
    for &(field, col) in wanted {
        let k = headers.iter().position(|h| h == col).ok_or_else(|| {
            err(
                path,
                "header",
                format!(
                    "missing column '{col}' (columns.{field} of the manifest); the file has: {}",
                    headers.iter().collect::<Vec<_>>().join(", ")
                ),
            )
        })?;
        idx.push(k);
    }
    let mut out = vec![Vec::new(); wanted.len()];
    for rec in rdr.records() {
        let rec = rec.map_err(|e| {
            let line = e.position().map(|p| p.line()).unwrap_or(0);
            err(path, format!("line {line}"), format!("unreadable row: {e}"))
        })?;
        let line = rec.position().map(|p| p.line()).unwrap_or(0);
        for (c, (&k, &(_, col))) in idx.iter().zip(wanted).enumerate() {
            let s = rec.get(k).unwrap_or("");
            let v: f64 = s.parse().map_err(|_| {
                err(
                    path,
                    format!("line {line}, column '{col}'"),
                    format!("expected a number, got '{s}'"),
                )
            })?;
            if !v.is_finite() {
                return Err(err(
                    path,
                    format!("line {line}, column '{col}'"),
                    format!("expected a finite number, got '{s}'"),
                ));
            }
            out[c].push(v);
        }
    }
    if out[0].len() < 3 {
        return Err(err(
            path,
            "(file)",
            format!("has {} data rows; expected at least 3", out[0].len()),
        ));
    }
    // The first column is the displacement: strictly increasing.
    let x = &out[0];
    for k in 1..x.len() {
        if x[k] <= x[k - 1] {
            return Err(err(
                path,
                format!("data row {} (column '{}')", k + 1, wanted[0].1),
                format!(
                    "displacement not increasing: {} after {}; expected a strictly increasing {}",
                    x[k],
                    x[k - 1],
                    wanted[0].0
                ),
            ));
        }
    }
    Ok(out)
}

fn required<'a>(file: &Path, c: &'a Option<Col>, name: &str) -> Result<&'a Col, MeasurementError> {
    c.as_ref().ok_or_else(|| {
        err(
            file,
            format!("columns.{name}"),
            "missing; expected { column = \"…\", unit = \"…\" }",
        )
    })
}

/// Reads a measurement from its manifest (and the CSV files it names).
pub fn load(manifest: &Path) -> Result<Measurement, MeasurementError> {
    let text = std::fs::read_to_string(manifest)
        .map_err(|e| err(manifest, "(file)", format!("cannot read: {e}")))?;
    if text.trim().is_empty() {
        return Err(err(
            manifest,
            "(file)",
            "is empty; expected a measurement manifest (test, data, [conditions], [columns])",
        ));
    }
    let m: Manifest = toml::from_str(&text).map_err(|e: toml::de::Error| {
        let line = e
            .span()
            .map(|sp| text[..sp.start.min(text.len())].lines().count().max(1))
            .unwrap_or(0);
        err(
            manifest,
            format!("line {line}"),
            e.message().trim().replace('\n', "; "),
        )
    })?;
    let base = manifest.parent().unwrap_or(Path::new("."));
    let files: Vec<PathBuf> = std::iter::once(&m.data)
        .chain(&m.replicates)
        .map(|f| base.join(f))
        .collect();
    let c = &m.conditions;
    let nz = &m.noise;
    let pos = |v: f64, field: &str, what: &str| -> Result<f64, MeasurementError> {
        if v > 0.0 {
            Ok(v)
        } else {
            Err(err(
                manifest,
                field,
                format!("expected {what} > 0, got {v}"),
            ))
        }
    };
    let (data, noise, area_corrected) = match m.test {
        TestKind::DirectShear => {
            no_extra(
                manifest,
                c,
                "conditions",
                &[
                    "normal_stress",
                    "rubber_fraction",
                    "porosity",
                    "box_diameter",
                    "box_height",
                    "grain_size_min",
                    "grain_size_max",
                    "shear_rate",
                ],
            )?;
            let rubber_fraction = number(manifest, c, "conditions", "rubber_fraction")?;
            if !(0.0..1.0).contains(&rubber_fraction) {
                return Err(err(
                    manifest,
                    "conditions.rubber_fraction",
                    format!(
                        "expected a mass fraction in [0, 1) (0.1 for 10 %), got {rubber_fraction}"
                    ),
                ));
            }
            let porosity = number(manifest, c, "conditions", "porosity")?;
            if !(porosity > 0.0 && porosity < 1.0) {
                return Err(err(
                    manifest,
                    "conditions.porosity",
                    format!("expected a value in (0, 1), got {porosity}"),
                ));
            }
            let cond = ShearConditions {
                normal_stress: pos(
                    quantity(manifest, c, "conditions", "normal_stress", Dim::Pressure)?,
                    "conditions.normal_stress",
                    "a stress",
                )?,
                rubber_fraction,
                porosity,
                box_diameter: pos(
                    quantity(manifest, c, "conditions", "box_diameter", Dim::Length)?,
                    "conditions.box_diameter",
                    "a length",
                )?,
                box_height: pos(
                    quantity(manifest, c, "conditions", "box_height", Dim::Length)?,
                    "conditions.box_height",
                    "a length",
                )?,
                grain_size_min: pos(
                    quantity(manifest, c, "conditions", "grain_size_min", Dim::Length)?,
                    "conditions.grain_size_min",
                    "a length",
                )?,
                grain_size_max: pos(
                    quantity(manifest, c, "conditions", "grain_size_max", Dim::Length)?,
                    "conditions.grain_size_max",
                    "a length",
                )?,
                shear_rate: pos(
                    quantity(manifest, c, "conditions", "shear_rate", Dim::Velocity)?,
                    "conditions.shear_rate",
                    "a speed",
                )?,
            };
            if cond.grain_size_max < cond.grain_size_min {
                return Err(err(
                    manifest,
                    "conditions.grain_size_max",
                    format!(
                        "expected ≥ grain_size_min, got {} < {} m",
                        cond.grain_size_max, cond.grain_size_min
                    ),
                ));
            }
            let cols = &m.columns;
            let h = required(
                manifest,
                &cols.horizontal_displacement,
                "horizontal_displacement",
            )?;
            let s = required(manifest, &cols.shear, "shear")?;
            let v = required(
                manifest,
                &cols.vertical_displacement,
                "vertical_displacement",
            )?;
            let sign = match cols.vertical_positive {
                Some(VerticalSign::Dilation) => 1.0,
                Some(VerticalSign::Compression) => -1.0,
                None => return Err(err(manifest, "columns.vertical_positive", "missing; expected \"dilation\" or \"compression\" (what a positive vertical displacement means)")),
            };
            let (fh, _) = unit_factor(
                manifest,
                "columns.horizontal_displacement",
                &h.unit,
                &[Dim::Length],
            )?;
            let (fs, ds) = unit_factor(
                manifest,
                "columns.shear",
                &s.unit,
                &[Dim::Pressure, Dim::Force],
            )?;
            let (fv, _) = unit_factor(
                manifest,
                "columns.vertical_displacement",
                &v.unit,
                &[Dim::Length],
            )?;
            let fn_ = match &cols.normal_stress {
                Some(n) => Some(
                    unit_factor(manifest, "columns.normal_stress", &n.unit, &[Dim::Pressure])?.0,
                ),
                None => None,
            };
            let d = cond.box_diameter;
            let mut curves = Vec::new();
            for f in &files {
                let mut want = vec![
                    ("horizontal_displacement", h.column.as_str()),
                    ("shear", s.column.as_str()),
                    ("vertical_displacement", v.column.as_str()),
                ];
                if let Some(n) = &cols.normal_stress {
                    want.push(("normal_stress", n.column.as_str()));
                }
                let cs = read_csv(f, &want)?;
                let dh: Vec<f64> = cs[0].iter().map(|x| x * fh).collect();
                let tau: Vec<f64> = cs[1]
                    .iter()
                    .zip(&dh)
                    .map(|(x, &u)| match ds {
                        Dim::Force => {
                            x * fs
                                / if cols.area_corrected {
                                    overlap_area(d, u)
                                } else {
                                    0.25 * std::f64::consts::PI * d * d
                                }
                        }
                        _ => x * fs,
                    })
                    .collect();
                let dv = cs[2].iter().map(|x| sign * x * fv).collect();
                let sigma_n = fn_.map(|k| cs[3].iter().map(|x| x * k).collect());
                curves.push(ShearCurve {
                    dh,
                    tau,
                    dv,
                    sigma_n,
                });
            }
            no_extra(
                manifest,
                nz,
                "noise",
                &["shear_stress", "vertical_displacement"],
            )?;
            let noise = if nz.is_empty() {
                Noise::default()
            } else {
                Noise {
                    shear_stress: quantity(manifest, nz, "noise", "shear_stress", Dim::Pressure)?,
                    vertical_displacement: quantity(
                        manifest,
                        nz,
                        "noise",
                        "vertical_displacement",
                        Dim::Length,
                    )?,
                    force: 0.0,
                }
            };
            (
                Data::DirectShear {
                    conditions: cond,
                    curves,
                },
                noise,
                cols.area_corrected,
            )
        }
        TestKind::FibreTension => {
            no_extra(manifest, c, "conditions", &["fibre_length", "fibre_width"])?;
            let fibre_length = pos(
                quantity(manifest, c, "conditions", "fibre_length", Dim::Length)?,
                "conditions.fibre_length",
                "a length",
            )?;
            let fibre_width = pos(
                quantity(manifest, c, "conditions", "fibre_width", Dim::Length)?,
                "conditions.fibre_width",
                "a length",
            )?;
            let cols = &m.columns;
            let e = required(manifest, &cols.elongation, "elongation")?;
            let f = required(manifest, &cols.force, "force")?;
            let (fe, _) = unit_factor(manifest, "columns.elongation", &e.unit, &[Dim::Length])?;
            let (ff, _) = unit_factor(manifest, "columns.force", &f.unit, &[Dim::Force])?;
            let mut curves = Vec::new();
            for p in &files {
                let cs = read_csv(
                    p,
                    &[
                        ("elongation", e.column.as_str()),
                        ("force", f.column.as_str()),
                    ],
                )?;
                curves.push(TensionCurve {
                    elongation: cs[0].iter().map(|x| x * fe).collect(),
                    force: cs[1].iter().map(|x| x * ff).collect(),
                });
            }
            no_extra(manifest, nz, "noise", &["force"])?;
            let noise = if nz.is_empty() {
                Noise::default()
            } else {
                Noise {
                    force: quantity(manifest, nz, "noise", "force", Dim::Force)?,
                    ..Default::default()
                }
            };
            (
                Data::FibreTension {
                    fibre_length,
                    fibre_width,
                    curves,
                },
                noise,
                false,
            )
        }
    };
    let stated = noise.shear_stress > 0.0 || noise.force > 0.0;
    if !stated && m.replicates.is_empty() {
        return Err(err(
            manifest,
            "noise",
            "no noise estimate and no replicates; expected [noise] (one standard deviation) or `replicates = [\"…csv\"]`",
        ));
    }
    if [noise.shear_stress, noise.vertical_displacement, noise.force]
        .iter()
        .any(|&x| x < 0.0)
    {
        return Err(err(manifest, "noise", "expected standard deviations ≥ 0"));
    }
    Ok(Measurement {
        manifest: manifest.to_path_buf(),
        kind: m.test,
        data,
        area_corrected,
        noise,
    })
}

/// Overlap area of two circles of diameter `d` offset by `u` (the sheared section).
pub fn overlap_area(d: f64, u: f64) -> f64 {
    let r = 0.5 * d;
    let u = u.abs().min(d);
    2.0 * r * r * (u / (2.0 * r)).acos() - 0.5 * u * (4.0 * r * r - u * u).sqrt()
}

/// The CSV text of a direct-shear curve as `synth` writes it: `dh_mm,tau_kPa,dv_mm,sigma_n_kPa`
/// (µm, 10 Pa, µm, 10 Pa resolution; dilation positive, τ on the nominal area); σn is
/// `normal_stress` where the curve has none.
pub fn shear_csv(curve: &ShearCurve, normal_stress: f64) -> String {
    let mut csv = String::from("dh_mm,tau_kPa,dv_mm,sigma_n_kPa\n");
    for k in 0..curve.dh.len() {
        let sn = curve
            .sigma_n
            .as_ref()
            .map(|s| s[k])
            .unwrap_or(normal_stress);
        csv.push_str(&format!(
            "{:.6},{:.5},{:.6},{:.5}\n",
            curve.dh[k] * 1e3,
            curve.tau[k] * 1e-3,
            curve.dv[k] * 1e3,
            sn * 1e-3
        ));
    }
    csv
}

/// The manifest of a direct-shear measurement written by us (`shear_csv` columns): `comment`
/// (whole `#` lines) first, `files[0]` the data, the rest replicates, and the noise if given.
pub fn manifest_text(
    comment: &str,
    c: &ShearConditions,
    files: &[String],
    noise: Option<&Noise>,
) -> String {
    // Nine significant digits: the value read back is the one a lab would type (no 1-ulp tails).
    let g = |x: f64| format!("{}", format!("{x:.9e}").parse::<f64>().unwrap_or(x));
    let reps: Vec<String> = files[1..].iter().map(|f| format!("\"{f}\"")).collect();
    let mut t = format!(
        "{comment}test = \"direct_shear\"\ndata = \"{}\"\n",
        files[0]
    );
    if !reps.is_empty() {
        t += &format!("replicates = [{}]\n", reps.join(", "));
    }
    t += &format!(
        "\n[conditions]\nnormal_stress = \"{} kPa\"\nrubber_fraction = {}\nporosity = {}\nbox_diameter = \"{} mm\"\nbox_height = \"{} mm\"\ngrain_size_min = \"{} mm\"\ngrain_size_max = \"{} mm\"\nshear_rate = \"{} mm/s\"\n\n[columns]\nhorizontal_displacement = {{ column = \"dh_mm\", unit = \"mm\" }}\nshear = {{ column = \"tau_kPa\", unit = \"kPa\" }}\nvertical_displacement = {{ column = \"dv_mm\", unit = \"mm\" }}\nnormal_stress = {{ column = \"sigma_n_kPa\", unit = \"kPa\" }}\narea_corrected = false\nvertical_positive = \"dilation\"\n",
        g(c.normal_stress * 1e-3),
        g(c.rubber_fraction),
        g(c.porosity),
        g(c.box_diameter * 1e3),
        g(c.box_height * 1e3),
        g(c.grain_size_min * 1e3),
        g(c.grain_size_max * 1e3),
        g(c.shear_rate * 1e3),
    );
    if let Some(n) = noise {
        t += &format!(
            "\n[noise]\nshear_stress = \"{} kPa\"\nvertical_displacement = \"{} mm\"\n",
            g(n.shear_stress * 1e-3),
            g(n.vertical_displacement * 1e3),
        );
    }
    t
}

/// Writes a direct-shear measurement as a lab would: `test.csv` (and, for further specimens,
/// the replicates `rep2.csv`, `rep3.csv`, …) in mm and kPa (nominal area, dilation positive) and
/// `measurement.toml`, each atomically. Returns the manifest's path.
pub fn write_shear(
    dir: &Path,
    conditions: &ShearConditions,
    curves: &[ShearCurve],
    noise: Noise,
    comment: &str,
) -> Result<PathBuf, String> {
    let names: Vec<String> = (0..curves.len())
        .map(|k| match k {
            0 => "test.csv".to_string(),
            _ => format!("rep{}.csv", k + 1),
        })
        .collect();
    let manifest = manifest_text(&format!("# {comment}\n"), conditions, &names, Some(&noise));
    let io = |e: crate::io::atomic::IoError| e.to_string();
    for (c, name) in curves.iter().zip(&names) {
        let csv = shear_csv(c, conditions.normal_stress);
        crate::io::atomic::write_atomic(&dir.join(name), csv.as_bytes()).map_err(io)?;
    }
    let p = dir.join("measurement.toml");
    crate::io::atomic::write_atomic(&p, manifest.as_bytes()).map_err(io)?;
    Ok(p)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn overlap_area_limits() {
        let d = 0.07;
        let a0 = 0.25 * std::f64::consts::PI * d * d;
        assert!((overlap_area(d, 0.0) - a0).abs() < 1e-15);
        assert!(overlap_area(d, d).abs() < 1e-15);
        // Small offset: A ≈ A0 − d·u (the lens lost is a strip of width u across the diameter).
        let u = 1e-5;
        assert!((overlap_area(d, u) - (a0 - d * u)).abs() < 1e-12);
    }
}

//! PNG line plots (force–displacement curves, energy histories, ...) with plotters.
//!
//! Text uses the DejaVu Sans font embedded in the binary (crate `dejavu`), registered with
//! plotters under the family name `"sans-serif"`, so plots render on a machine without system
//! fonts or fontconfig. The picture is drawn into an in-memory RGB buffer, encoded to PNG by
//! plotters' bitmap encoder (the `image` crate, through a temporary `.png` file since it is not
//! a direct dependency of this crate) and the bytes are written with
//! [`crate::io::atomic::AtomicFile`], so a plot file is never half-written.
//!
//! ```no_run
//! use sandrubber::io::plot::{write_line_plot, LinePlot, Series};
//! # fn main() -> Result<(), sandrubber::io::plot::PlotError> {
//! let s = Series { label: "dense sand".into(), x: vec![0.0, 1.0, 2.0], y: vec![0.0, 40.0, 55.0] };
//! write_line_plot(
//!     "runs/x/shear.png".as_ref(),
//!     &LinePlot {
//!         title: "Direct shear",
//!         x_label: "shear displacement [mm]",
//!         y_label: "shear stress [kPa]",
//!         series: &[s],
//!     },
//! )?;
//! # Ok(()) }
//! ```

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Once;

use plotters::prelude::*;
use plotters::style::{register_font, FontStyle};

use std::io::Write;

use crate::io::atomic::{AtomicFile, IoError};

/// Width of every plot in pixels.
pub const WIDTH: u32 = 900;
/// Height of every plot in pixels.
pub const HEIGHT: u32 = 600;

/// One curve: `x[i]`, `y[i]` pairs joined in order. Points where either value is NaN or
/// infinite are skipped and break the line.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Series {
    /// Legend text.
    pub label: String,
    /// Abscissae.
    pub x: Vec<f64>,
    /// Ordinates; must have the same length as `x`.
    pub y: Vec<f64>,
}

/// A line plot: title, axis labels (give the units, e.g. `"displacement [mm]"`) and curves.
#[derive(Debug, Clone, Copy)]
pub struct LinePlot<'a> {
    /// Caption above the plot.
    pub title: &'a str,
    /// Label of the horizontal axis, with units.
    pub x_label: &'a str,
    /// Label of the vertical axis, with units.
    pub y_label: &'a str,
    /// The curves, each in its own colour with a legend entry.
    pub series: &'a [Series],
}

/// Failure to produce a plot.
#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    /// A series has different numbers of x and y values.
    #[error("cannot plot '{}': series '{label}' has {x_len} x values but {y_len} y values", path.display())]
    LengthMismatch {
        /// The plot file.
        path: PathBuf,
        /// The series' label.
        label: String,
        /// Number of x values.
        x_len: usize,
        /// Number of y values.
        y_len: usize,
    },
    /// The embedded font could not be registered with plotters.
    #[error("cannot plot '{}': the embedded DejaVu Sans font could not be loaded", path.display())]
    Font {
        /// The plot file.
        path: PathBuf,
    },
    /// plotters failed while drawing or encoding the PNG.
    #[error("cannot plot '{}': {message}", path.display())]
    Render {
        /// The plot file.
        path: PathBuf,
        /// plotters' error text.
        message: String,
    },
    /// The PNG could not be written.
    #[error(transparent)]
    Io(#[from] IoError),
}

/// Registers DejaVu Sans (regular, bold, oblique) as plotters' `"sans-serif"` family, once per
/// process. Returns whether the regular face is available.
fn register_fonts() -> bool {
    static ONCE: Once = Once::new();
    static OK: AtomicBool = AtomicBool::new(false);
    ONCE.call_once(|| {
        let ok = register_font("sans-serif", FontStyle::Normal, dejavu::sans::regular()).is_ok();
        // Optional faces: a failure only affects text explicitly styled bold or oblique.
        let _ = register_font("sans-serif", FontStyle::Bold, dejavu::sans::bold());
        let _ = register_font("sans-serif", FontStyle::Oblique, dejavu::sans::oblique());
        let _ = register_font("sans-serif", FontStyle::Italic, dejavu::sans::oblique());
        OK.store(ok, Ordering::SeqCst);
    });
    OK.load(Ordering::SeqCst)
}

/// Ten well-separated colours (matplotlib's "tab10"), cycled through the series.
const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// Splits a series into runs of consecutive finite points (NaN/inf points break the line).
fn finite_runs(s: &Series) -> Vec<Vec<(f64, f64)>> {
    let mut runs = Vec::new();
    let mut run = Vec::new();
    for (&x, &y) in s.x.iter().zip(&s.y) {
        if x.is_finite() && y.is_finite() {
            run.push((x, y));
        } else if !run.is_empty() {
            runs.push(std::mem::take(&mut run));
        }
    }
    if !run.is_empty() {
        runs.push(run);
    }
    runs
}

/// A drawable axis range around finite `[lo, hi]`: padded by `pad` of the span, a degenerate
/// range (single point, constant value) widened around its value, no data → `0..1`.
fn axis_range(lo: f64, hi: f64, pad: f64) -> (f64, f64) {
    // Keep far from f64::MAX so that spans and key points stay finite inside plotters.
    const LIMIT: f64 = 1e300;
    if !(lo.is_finite() && hi.is_finite()) || lo > hi {
        return (0.0, 1.0);
    }
    let (lo, hi) = (lo.clamp(-LIMIT, LIMIT), hi.clamp(-LIMIT, LIMIT));
    let span = hi - lo;
    // A span below ~1e-12 of the magnitude cannot be labelled distinctly: treat as constant.
    let scale = lo.abs().max(hi.abs());
    if span <= scale * 1e-12 || span == 0.0 {
        let mid = 0.5 * (lo + hi);
        let half = if mid == 0.0 { 1.0 } else { 0.05 * mid.abs() };
        return (mid - half, mid + half);
    }
    (lo - pad * span, hi + pad * span)
}

/// One axis as drawn: its range in plotted units and the power of ten those are scaled by.
///
/// Very large or small magnitudes (energies of 1e-9 J, stiffnesses of 1e8 N/m) are plotted
/// in units of `10^exp` (a multiple of 3) with "× 1e-9" in the axis label: plotters cannot
/// place ticks on spans near `f64::EPSILON`, and short labels stay readable.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Axis {
    /// Lower end, in plotted units.
    lo: f64,
    /// Upper end, in plotted units.
    hi: f64,
    /// Data values are divided by `10^exp` for plotting.
    exp: i32,
    /// Decimals that tell neighbouring ticks apart.
    decimals: usize,
}

impl Axis {
    /// The axis for data spanning `[lo, hi]` (infinite or inverted when there is no data).
    fn new(lo: f64, hi: f64, pad: f64) -> Axis {
        let (lo, hi) = axis_range(lo, hi, pad);
        let max_abs = lo.abs().max(hi.abs());
        let exp = if (1e-3..1e5).contains(&max_abs) {
            0
        } else {
            ((max_abs.log10().floor() as i32).div_euclid(3) * 3).clamp(-300, 300)
        };
        let factor = 10f64.powi(exp);
        let (lo, hi) = (lo / factor, hi / factor);
        // Ticks are at least span/20 apart; one decimal more than that step's leading digit.
        let step = (hi - lo) / 20.0;
        let decimals = (-step.log10().floor()).clamp(0.0, 15.0) as usize;
        Axis {
            lo,
            hi,
            exp,
            decimals,
        }
    }

    /// A data value in plotted units.
    fn scale(&self, v: f64) -> f64 {
        v / 10f64.powi(self.exp)
    }

    /// The axis description, with the scale factor appended when there is one.
    fn describe(&self, label: &str) -> String {
        if self.exp == 0 {
            label.to_string()
        } else {
            format!("{label}   (× 1e{})", self.exp)
        }
    }

    /// A tick label with just enough decimals.
    fn tick(&self, v: f64) -> String {
        tick_label(v, self.decimals)
    }
}

/// `v` with `decimals` decimals, trailing zeros trimmed, never "-0".
fn tick_label(v: f64, decimals: usize) -> String {
    let s = format!("{v:.decimals$}");
    let s = if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.')
    } else {
        &s
    };
    if s == "-0" {
        "0".to_string()
    } else {
        s.to_string()
    }
}

/// Draws `plot` into an RGB buffer of `WIDTH`×`HEIGHT`.
fn render(plot: &LinePlot, buf: &mut [u8]) -> Result<(), String> {
    let runs: Vec<Vec<Vec<(f64, f64)>>> = plot.series.iter().map(finite_runs).collect();
    let (mut x_lo, mut x_hi, mut y_lo, mut y_hi) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for &(x, y) in runs.iter().flatten().flatten() {
        x_lo = x_lo.min(x);
        x_hi = x_hi.max(x);
        y_lo = y_lo.min(y);
        y_hi = y_hi.max(y);
    }
    let xa = Axis::new(x_lo, x_hi, 0.0);
    let ya = Axis::new(y_lo, y_hi, 0.05);
    let runs: Vec<Vec<Vec<(f64, f64)>>> = runs
        .into_iter()
        .map(|series| {
            series
                .into_iter()
                .map(|run| {
                    run.into_iter()
                        .map(|(x, y)| (xa.scale(x), ya.scale(y)))
                        .collect()
                })
                .collect()
        })
        .collect();

    let root = BitMapBackend::with_buffer(buf, (WIDTH, HEIGHT)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| e.to_string())?;
    let mut chart = ChartBuilder::on(&root)
        .caption(plot.title, ("sans-serif", 24))
        .margin(20)
        .x_label_area_size(55)
        .y_label_area_size(85)
        .build_cartesian_2d(xa.lo..xa.hi, ya.lo..ya.hi)
        .map_err(|e| e.to_string())?;
    chart
        .configure_mesh()
        .x_desc(xa.describe(plot.x_label))
        .y_desc(ya.describe(plot.y_label))
        .x_label_formatter(&|v| xa.tick(*v))
        .y_label_formatter(&|v| ya.tick(*v))
        .max_light_lines(4)
        .label_style(("sans-serif", 15))
        .axis_desc_style(("sans-serif", 17))
        .light_line_style(RGBColor(235, 235, 235))
        .bold_line_style(RGBColor(200, 200, 200))
        .draw()
        .map_err(|e| e.to_string())?;

    for (i, (series, runs)) in plot.series.iter().zip(&runs).enumerate() {
        let color = PALETTE[i % PALETTE.len()];
        // The first element drawn carries the legend entry, so an empty series still gets one.
        let mut labelled = false;
        let empty_run = Vec::new();
        let runs: Vec<&Vec<(f64, f64)>> = if runs.is_empty() {
            vec![&empty_run]
        } else {
            runs.iter().collect()
        };
        for run in runs {
            // An isolated point (single-point series, or between two NaNs) would be invisible
            // as a line: mark it.
            let ann = if run.len() == 1 {
                chart.draw_series(run.iter().map(|&p| Circle::new(p, 4, color.filled())))
            } else {
                chart.draw_series(LineSeries::new(run.iter().copied(), color.stroke_width(2)))
            }
            .map_err(|e| e.to_string())?;
            if !labelled {
                labelled = true;
                ann.label(series.label.as_str()).legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                });
            }
        }
    }
    if !plot.series.is_empty() {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .label_font(("sans-serif", 15))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()
            .map_err(|e| e.to_string())?;
    }
    root.present().map_err(|e| e.to_string())?;
    Ok(())
}

/// Removes a file when dropped (the temporary PNG of the encoder).
struct RemoveOnDrop(PathBuf);

impl Drop for RemoveOnDrop {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

/// Encodes an RGB buffer to PNG bytes. plotters' encoder (the `image` crate) only writes to a
/// path whose extension names the format, so it writes a hidden temporary `.png` next to the
/// target, which is read back and removed.
fn encode_png(path: &Path, buf: &[u8]) -> Result<Vec<u8>, PlotError> {
    static N: AtomicU64 = AtomicU64::new(0);
    let name = path.file_name().ok_or_else(|| {
        PlotError::Io(IoError::NotAFile {
            path: path.to_path_buf(),
        })
    })?;
    let mut tmp_name = std::ffi::OsString::from(".");
    tmp_name.push(name);
    tmp_name.push(format!(
        ".enc-{}-{}.png",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    ));
    let tmp = RemoveOnDrop(path.parent().unwrap_or(Path::new("")).join(tmp_name));
    let render_err = |message: String| PlotError::Render {
        path: path.to_path_buf(),
        message,
    };
    {
        let mut backend = BitMapBackend::new(&tmp.0, (WIDTH, HEIGHT));
        backend
            .blit_bitmap((0, 0), (WIDTH, HEIGHT), buf)
            .map_err(|e| render_err(e.to_string()))?;
        backend.present().map_err(|e| {
            render_err(format!(
                "PNG encoding into '{}' failed: {e}",
                tmp.0.display()
            ))
        })?;
    }
    std::fs::read(&tmp.0).map_err(|source| {
        PlotError::Io(IoError::Write {
            path: path.to_path_buf(),
            source,
        })
    })
}

/// Writes `plot` as a 900×600 PNG with title, axis labels, grid and legend.
///
/// Empty series keep their legend entry; NaN/infinite points are skipped (they break the line);
/// an isolated point is drawn as a dot; a constant or single-valued axis is widened so it can
/// be drawn. A series whose `x` and `y` lengths differ is an error.
pub fn write_line_plot(path: &Path, plot: &LinePlot) -> Result<(), PlotError> {
    for s in plot.series {
        if s.x.len() != s.y.len() {
            return Err(PlotError::LengthMismatch {
                path: path.to_path_buf(),
                label: s.label.clone(),
                x_len: s.x.len(),
                y_len: s.y.len(),
            });
        }
    }
    write_rendered(path, |buf| render(plot, buf))
}

/// Renders with `draw` into a `WIDTH`×`HEIGHT` RGB buffer and writes the PNG atomically (shared
/// by every plot kind of the crate).
pub(crate) fn write_rendered(
    path: &Path,
    draw: impl FnOnce(&mut [u8]) -> Result<(), String>,
) -> Result<(), PlotError> {
    if !register_fonts() {
        return Err(PlotError::Font {
            path: path.to_path_buf(),
        });
    }
    // Open the output first: a missing directory or a read-only disk is reported as such
    // before any drawing.
    let mut out = AtomicFile::create(path)?;
    let mut buf = vec![0u8; (WIDTH * HEIGHT * 3) as usize];
    // plotters is not documented to be panic-free on every input; keep a panic inside it
    // from taking the simulation down with it.
    let drawn = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| draw(&mut buf)));
    match drawn {
        Ok(Ok(())) => {}
        Ok(Err(message)) => {
            return Err(PlotError::Render {
                path: path.to_path_buf(),
                message,
            })
        }
        Err(_) => {
            return Err(PlotError::Render {
                path: path.to_path_buf(),
                message: "plotters panicked while drawing".into(),
            })
        }
    }
    let png = encode_png(path, &buf)?;
    out.write_all(&png).map_err(|e| out.write_error(e))?;
    out.commit()?;
    Ok(())
}

/// The palette colour `i` (cycled).
pub(crate) fn palette(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

#[cfg(test)]
mod tests {
    use super::*;

    const PNG_SIGNATURE: [u8; 8] = [0x89, b'P', b'N', b'G', b'\r', b'\n', 0x1a, b'\n'];

    fn test_dir(tag: &str) -> PathBuf {
        let dir =
            std::env::temp_dir().join(format!("sandrubber-plot-unit-{}-{tag}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    fn entries(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    /// Checks the PNG signature and the IHDR size, returns the file length.
    fn check_png(path: &Path) -> usize {
        let bytes = std::fs::read(path).unwrap();
        assert_eq!(bytes[..8], PNG_SIGNATURE, "{} is not a PNG", path.display());
        assert_eq!(&bytes[12..16], b"IHDR");
        let w = u32::from_be_bytes(bytes[16..20].try_into().unwrap());
        let h = u32::from_be_bytes(bytes[20..24].try_into().unwrap());
        assert_eq!((w, h), (WIDTH, HEIGHT));
        bytes.len()
    }

    #[test]
    fn writes_a_png_with_curves_and_text() {
        let dir = test_dir("basic");
        let p = dir.join("shear.png");
        let x: Vec<f64> = (0..200).map(|i| i as f64 * 0.05).collect();
        let series = [
            Series {
                label: "sand, σn = 100 kPa".into(),
                y: x.iter().map(|d| 80.0 * (1.0 - (-d).exp())).collect(),
                x: x.clone(),
            },
            Series {
                label: "sand + 30 % rubber".into(),
                y: x.iter()
                    .map(|d| {
                        if (2.0..2.5).contains(d) {
                            f64::NAN
                        } else {
                            55.0 * d.tanh()
                        }
                    })
                    .collect(),
                x: x.clone(),
            },
        ];
        write_line_plot(
            &p,
            &LinePlot {
                title: "Direct shear test",
                x_label: "shear displacement [mm]",
                y_label: "shear stress [kPa]",
                series: &series,
            },
        )
        .unwrap();
        let len = check_png(&p);
        assert!(len > 10_000, "PNG suspiciously small: {len} bytes");
        assert_eq!(entries(&dir), vec!["shear.png".to_string()]);
        if std::env::var_os("SANDRUBBER_KEEP_PLOTS").is_none() {
            let _ = std::fs::remove_dir_all(&dir);
        }
    }

    #[test]
    fn degenerate_inputs_still_plot() {
        let dir = test_dir("degenerate");
        let cases: Vec<(&str, Vec<Series>)> = vec![
            ("none", vec![]),
            (
                "empty",
                vec![Series {
                    label: "empty".into(),
                    ..Default::default()
                }],
            ),
            (
                "single",
                vec![Series {
                    label: "one point".into(),
                    x: vec![2.0],
                    y: vec![3.0],
                }],
            ),
            (
                "constant",
                vec![Series {
                    label: "flat".into(),
                    x: vec![0.0, 1.0, 2.0],
                    y: vec![0.0; 3],
                }],
            ),
            (
                "all_nan",
                vec![Series {
                    label: "nan".into(),
                    x: vec![f64::NAN; 3],
                    y: vec![1.0, f64::INFINITY, 2.0],
                }],
            ),
            (
                "huge",
                vec![Series {
                    label: "huge".into(),
                    x: vec![-f64::MAX, f64::MAX],
                    y: vec![f64::MIN_POSITIVE, 1e300],
                }],
            ),
            (
                "tiny_span",
                vec![Series {
                    label: "tiny".into(),
                    x: vec![1.0, 1.0 + 1e-15],
                    y: vec![1e-20, 2e-20],
                }],
            ),
        ];
        for (name, series) in &cases {
            let p = dir.join(format!("{name}.png"));
            write_line_plot(
                &p,
                &LinePlot {
                    title: name,
                    x_label: "x [m]",
                    y_label: "y [N]",
                    series,
                },
            )
            .unwrap_or_else(|e| panic!("{name}: {e}"));
            check_png(&p);
        }
        assert_eq!(entries(&dir).len(), cases.len(), "{:?}", entries(&dir));
        if std::env::var_os("SANDRUBBER_KEEP_PLOTS").is_none() {
            let _ = std::fs::remove_dir_all(&dir);
        }
    }

    #[test]
    fn length_mismatch_is_an_error() {
        let dir = test_dir("mismatch");
        let p = dir.join("bad.png");
        let s = [Series {
            label: "bad".into(),
            x: vec![1.0, 2.0],
            y: vec![1.0],
        }];
        let err = write_line_plot(
            &p,
            &LinePlot {
                title: "t",
                x_label: "x",
                y_label: "y",
                series: &s,
            },
        )
        .unwrap_err();
        assert!(
            err.to_string()
                .contains("series 'bad' has 2 x values but 1 y values"),
            "{err}"
        );
        assert!(entries(&dir).is_empty());
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn missing_directory_is_an_io_error() {
        let dir = test_dir("missing");
        let p = dir.join("no/such/plot.png");
        let s = [Series {
            label: "a".into(),
            x: vec![0.0, 1.0],
            y: vec![0.0, 1.0],
        }];
        let err = write_line_plot(
            &p,
            &LinePlot {
                title: "t",
                x_label: "x",
                y_label: "y",
                series: &s,
            },
        )
        .unwrap_err();
        assert!(err.to_string().contains("no/such/plot.png"), "{err}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn axes_scale_extreme_magnitudes_and_label_ticks_distinctly() {
        let a = Axis::new(0.0, 10.0, 0.0);
        assert_eq!((a.lo, a.hi, a.exp), (0.0, 10.0, 0));
        assert_eq!(a.tick(2.0), "2");
        let a = Axis::new(1.0e-9, 3.0e-9, 0.0);
        assert_eq!(a.exp, -9);
        assert!(
            (a.lo - 1.0).abs() < 1e-12 && (a.hi - 3.0).abs() < 1e-12,
            "{a:?}"
        );
        assert_eq!(a.describe("energy [J]"), "energy [J]   (× 1e-9)");
        assert_eq!(a.tick(1.5), "1.5");
        let a = Axis::new(2.0e7, 5.0e7, 0.0);
        assert_eq!(a.exp, 6);
        assert_eq!(a.tick(25.0), "25");
        // Porosity 0.3812 -> 0.3815: ticks 5e-5 apart need 5 decimals.
        let a = Axis::new(0.3812, 0.3815, 0.0);
        assert_eq!(a.tick(0.38125), "0.38125");
        assert_eq!(a.tick(0.3813), "0.3813");
        // Constant and single values are widened around the value, zero to ±1.
        assert_eq!(Axis::new(0.0, 0.0, 0.05).lo, -1.0);
        let a = Axis::new(2.0, 2.0, 0.05);
        assert!(
            (a.lo - 1.9).abs() < 1e-12 && (a.hi - 2.1).abs() < 1e-12,
            "{a:?}"
        );
        // No data.
        let a = Axis::new(f64::INFINITY, f64::NEG_INFINITY, 0.05);
        assert_eq!((a.lo, a.hi), (0.0, 1.0));
        assert_eq!(tick_label(-0.0001, 2), "0");
    }
}

//! The overlay plot of a measurement against the model: τ and the vertical displacement against
//! the horizontal displacement, the measured and the simulated band (mean ± 2σ, each σ the term
//! it contributes to the comparison's z: `analysis::lab::weights`), failing phases shaded. Same
//! conventions as [`crate::io::plot`]: embedded font, atomic PNG, an error instead of a panic.

use super::plot::{palette, write_rendered, PlotError, HEIGHT, WIDTH};
use crate::analysis::lab::{Band, Comparison};
use plotters::prelude::*;
use std::path::Path;

/// Writes the overlay of `cmp` to `path` (mm and kPa on the axes).
pub fn write_overlay(path: &Path, title: &str, cmp: &Comparison) -> Result<(), PlotError> {
    let failing: Vec<(f64, f64)> = cmp
        .phases
        .iter()
        .filter(|p| p.fails)
        .map(|p| (p.from * 1e3, p.to * 1e3))
        .collect();
    write_bands(
        path,
        title,
        &cmp.grid,
        &[("measured", &cmp.measured), ("model", &cmp.simulated)],
        &failing,
    )
}

/// Writes several bands (name, band on `grid`) over each other: τ and the vertical displacement,
/// mean ± 2σ each, the horizontal-displacement ranges `failing` (mm) shaded.
pub fn write_bands(
    path: &Path,
    title: &str,
    grid: &[f64],
    bands: &[(&str, &Band)],
    failing: &[(f64, f64)],
) -> Result<(), PlotError> {
    let x: Vec<f64> = grid.iter().map(|v| v * 1e3).collect();
    type Panel<'a> = (&'static str, f64, Vec<(&'a [f64], &'a [f64])>);
    let panels: [Panel; 2] = [
        (
            "τ (kPa)",
            1e-3,
            bands
                .iter()
                .map(|(_, b)| (b.mean.tau.as_slice(), b.sd_tau.as_slice()))
                .collect(),
        ),
        (
            "vertical displacement (mm, dilation +)",
            1e3,
            bands
                .iter()
                .map(|(_, b)| (b.mean.dv.as_slice(), b.sd_dv.as_slice()))
                .collect(),
        ),
    ];
    let failing = failing.to_vec();
    let names: Vec<String> = bands.iter().map(|b| b.0.to_string()).collect();
    let title = title.to_string();
    write_rendered(path, |buf| {
        let root = BitMapBackend::with_buffer(buf, (WIDTH, HEIGHT)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let root = root
            .titled(&title, ("sans-serif", 18))
            .map_err(|e| e.to_string())?;
        let areas = root.split_evenly((2, 1));
        for (area, (label, scale, curves)) in areas.iter().zip(panels) {
            let lo = |m: &[f64], s: &[f64]| -> Vec<f64> {
                m.iter()
                    .zip(s)
                    .map(|(a, b)| (a - 2.0 * b) * scale)
                    .collect()
            };
            let hi = |m: &[f64], s: &[f64]| -> Vec<f64> {
                m.iter()
                    .zip(s)
                    .map(|(a, b)| (a + 2.0 * b) * scale)
                    .collect()
            };
            let lims: Vec<(Vec<f64>, Vec<f64>)> =
                curves.iter().map(|(m, s)| (lo(m, s), hi(m, s))).collect();
            let all = lims
                .iter()
                .flat_map(|(l, h)| l.iter().chain(h))
                .filter(|v| v.is_finite());
            let (mut y0, mut y1) = all.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                (a.min(v), b.max(v))
            });
            if y1.partial_cmp(&y0) != Some(std::cmp::Ordering::Greater) {
                (y0, y1) = (y0 - 1.0, y0 + 1.0);
            }
            let pad = 0.05 * (y1 - y0);
            let (x0, x1) = (x[0], x[x.len() - 1].max(x[0] + 1e-9));
            let mut chart = ChartBuilder::on(area)
                .margin(10)
                .x_label_area_size(35)
                .y_label_area_size(70)
                .build_cartesian_2d(x0..x1, (y0 - pad)..(y1 + pad))
                .map_err(|e| e.to_string())?;
            chart
                .configure_mesh()
                .x_desc("horizontal displacement (mm)")
                .y_desc(label)
                .label_style(("sans-serif", 13))
                .axis_desc_style(("sans-serif", 14))
                .draw()
                .map_err(|e| e.to_string())?;
            for &(a, b) in &failing {
                chart
                    .draw_series(std::iter::once(Rectangle::new(
                        [(a, y0 - pad), (b, y1 + pad)],
                        RGBColor(255, 200, 200).mix(0.5).filled(),
                    )))
                    .map_err(|e| e.to_string())?;
            }
            for (k, ((l, h), name)) in lims.iter().zip(&names).enumerate() {
                let m = curves[k].0;
                let c = palette(k);
                let poly: Vec<(f64, f64)> = x
                    .iter()
                    .zip(h.iter())
                    .map(|(a, b)| (*a, *b))
                    .chain(x.iter().zip(l.iter()).rev().map(|(a, b)| (*a, *b)))
                    .collect();
                chart
                    .draw_series(std::iter::once(Polygon::new(poly, c.mix(0.25).filled())))
                    .map_err(|e| e.to_string())?;
                chart
                    .draw_series(LineSeries::new(
                        x.iter().zip(m.iter()).map(|(a, b)| (*a, b * scale)),
                        c.stroke_width(2),
                    ))
                    .map_err(|e| e.to_string())?
                    .label(format!("{name} (band ±2σ)"))
                    .legend(move |(px, py)| {
                        PathElement::new(vec![(px, py), (px + 20, py)], c.stroke_width(2))
                    });
            }
            chart
                .configure_series_labels()
                .position(emptiest_corner(&x, &lims, (x0, x1), (y0 - pad, y1 + pad)))
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .label_font(("sans-serif", 13))
                .draw()
                .map_err(|e| e.to_string())?;
        }
        root.present().map_err(|e| e.to_string())
    })
}

/// The corner of the plot where the legend hides least: the one whose box (40 % of the width,
/// 35 % of the height) holds the fewest points of the bands' edges.
fn emptiest_corner(
    x: &[f64],
    bands: &[(Vec<f64>, Vec<f64>)],
    (x0, x1): (f64, f64),
    (y0, y1): (f64, f64),
) -> SeriesLabelPosition {
    let (w, h) = (0.4 * (x1 - x0), 0.35 * (y1 - y0));
    let corners = [
        (SeriesLabelPosition::UpperLeft, x0, y1 - h),
        (SeriesLabelPosition::UpperRight, x1 - w, y1 - h),
        (SeriesLabelPosition::LowerLeft, x0, y0),
        (SeriesLabelPosition::LowerRight, x1 - w, y0),
    ];
    let count = |cx: f64, cy: f64| -> usize {
        bands
            .iter()
            .flat_map(|(l, u)| {
                x.iter()
                    .zip(l)
                    .chain(x.iter().zip(u))
                    .filter(move |(a, b)| **a >= cx && **a <= cx + w && **b >= cy && **b <= cy + h)
            })
            .count()
    };
    let mut best = (usize::MAX, SeriesLabelPosition::UpperLeft);
    for (pos, cx, cy) in corners {
        let n = count(cx, cy);
        if n < best.0 {
            best = (n, pos);
        }
    }
    best.1
}

#[cfg(test)]
mod tests {
    use super::emptiest_corner;
    use plotters::prelude::SeriesLabelPosition;

    /// A τ-like band (rising fast, then flat near the top) leaves the lower right free; a
    /// falling one the upper right; a rising diagonal the upper left.
    #[test]
    fn the_legend_goes_where_the_bands_are_not() {
        let x: Vec<f64> = (0..=100).map(|k| k as f64 / 100.0).collect();
        let band = |f: &dyn Fn(f64) -> f64| -> Vec<(Vec<f64>, Vec<f64>)> {
            let m: Vec<f64> = x.iter().map(|&a| f(a)).collect();
            vec![(
                m.iter().map(|v| v - 0.05).collect(),
                m.iter().map(|v| v + 0.05).collect(),
            )]
        };
        let at = |f: &dyn Fn(f64) -> f64| {
            format!(
                "{:?}",
                emptiest_corner(&x, &band(f), (0.0, 1.0), (0.0, 1.0))
            )
        };
        let name = |p: SeriesLabelPosition| format!("{p:?}");
        assert_eq!(
            at(&|a| (1.0 - (-8.0 * a).exp()) * 0.9),
            name(SeriesLabelPosition::LowerRight)
        );
        assert_eq!(at(&|a| 1.0 - a), name(SeriesLabelPosition::UpperRight));
        assert_eq!(at(&|a| a), name(SeriesLabelPosition::UpperLeft));
    }
}

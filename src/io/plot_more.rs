//! Further plot kinds of the direct-shear outputs: a scatter coloured by a value (a vertical
//! section of the displacement field), a rose diagram of contact-normal orientations, and grouped
//! bars (shares of strong contacts). Same conventions as [`crate::io::plot`]: embedded font,
//! atomic PNG, an error instead of a panic.

use super::plot::{palette, write_rendered, PlotError, HEIGHT, WIDTH};
use plotters::prelude::*;
use std::path::Path;

/// Blue (low) – white – red (high) colour map over `[lo, hi]`.
fn diverging(v: f64, lo: f64, hi: f64) -> RGBColor {
    let t = if hi > lo {
        ((v - lo) / (hi - lo)).clamp(0.0, 1.0)
    } else {
        0.5
    };
    let (r, g, b) = if t < 0.5 {
        let s = t / 0.5;
        (s, s, 1.0)
    } else {
        let s = (1.0 - t) / 0.5;
        (1.0, s, s)
    };
    RGBColor((r * 255.0) as u8, (g * 255.0) as u8, (b * 255.0) as u8)
}

/// Points `(x, y, value)` drawn as discs of radius `size` (data units), coloured by value on a
/// symmetric blue–white–red scale; the colour bar's range is printed in the title.
pub fn write_scatter(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    points: &[(f64, f64, f64, f64)],
    value_label: &str,
) -> Result<(), PlotError> {
    let finite: Vec<_> = points
        .iter()
        .filter(|p| p.0.is_finite() && p.1.is_finite() && p.2.is_finite())
        .collect();
    let vmax = finite
        .iter()
        .map(|p| p.2.abs())
        .fold(0.0, f64::max)
        .max(1e-300);
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for p in &finite {
        x0 = x0.min(p.0 - p.3);
        x1 = x1.max(p.0 + p.3);
        y0 = y0.min(p.1 - p.3);
        y1 = y1.max(p.1 + p.3);
    }
    if !(x1 > x0 && y1 > y0) {
        (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
    }
    let title = format!("{title} — colour: {value_label}, blue −{vmax:.3} … red +{vmax:.3}");
    write_rendered(path, |buf| {
        let root = BitMapBackend::with_buffer(buf, (WIDTH, HEIGHT)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title.as_str(), ("sans-serif", 18))
            .margin(20)
            .x_label_area_size(50)
            .y_label_area_size(70)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|e| e.to_string())?;
        chart
            .configure_mesh()
            .x_desc(x_label)
            .y_desc(y_label)
            .label_style(("sans-serif", 15))
            .axis_desc_style(("sans-serif", 17))
            .draw()
            .map_err(|e| e.to_string())?;
        let px_per_unit = (WIDTH as f64 - 110.0) / (x1 - x0);
        chart
            .draw_series(finite.iter().map(|p| {
                let r = ((p.3 * px_per_unit) as i32).max(1);
                Circle::new((p.0, p.1), r, diverging(p.2, -vmax, vmax).filled())
            }))
            .map_err(|e| e.to_string())?;
        root.present().map_err(|e| e.to_string())
    })
}

/// Rose diagram: each series gives counts in equal bins over `[0°, 180°)` (orientation in the
/// x–z plane, 0° = +x, 90° = vertical); drawn as a closed polar curve of the bin frequencies,
/// mirrored to `[180°, 360°)` since an orientation has no sign.
pub fn write_rose(
    path: &Path,
    title: &str,
    series: &[(String, Vec<usize>)],
) -> Result<(), PlotError> {
    let curves: Vec<(String, Vec<(f64, f64)>)> = series
        .iter()
        .map(|(label, bins)| {
            let total = bins.iter().sum::<usize>().max(1) as f64;
            let nb = bins.len().max(1);
            let mut pts = Vec::new();
            for half in 0..2 {
                for (k, &c) in bins.iter().enumerate() {
                    let f = c as f64 / total;
                    let a0 = (180.0 * half as f64 + 180.0 * k as f64 / nb as f64).to_radians();
                    let a1 =
                        (180.0 * half as f64 + 180.0 * (k + 1) as f64 / nb as f64).to_radians();
                    pts.push((f * a0.cos(), f * a0.sin()));
                    pts.push((f * a1.cos(), f * a1.sin()));
                }
            }
            if let Some(&p) = pts.first() {
                pts.push(p);
            }
            (label.clone(), pts)
        })
        .collect();
    let rmax = curves
        .iter()
        .flat_map(|c| c.1.iter())
        .map(|p| p.0.hypot(p.1))
        .fold(0.0, f64::max)
        .max(1e-12)
        * 1.1;
    write_rendered(path, |buf| {
        let root = BitMapBackend::with_buffer(buf, (WIDTH, HEIGHT)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 20))
            .margin(20)
            .build_cartesian_2d(-1.5 * rmax..1.5 * rmax, -rmax..rmax)
            .map_err(|e| e.to_string())?;
        // Frequency circles and the horizontal/vertical axes.
        for k in 1..=4 {
            let r = rmax / 1.1 * k as f64 / 4.0;
            chart
                .draw_series(std::iter::once(PathElement::new(
                    (0..=72)
                        .map(|i| {
                            let a = (i as f64 * 5.0).to_radians();
                            (r * a.cos(), r * a.sin())
                        })
                        .collect::<Vec<_>>(),
                    RGBColor(210, 210, 210),
                )))
                .map_err(|e| e.to_string())?;
        }
        for (a, b) in [((-rmax, 0.0), (rmax, 0.0)), ((0.0, -rmax), (0.0, rmax))] {
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![a, b],
                    RGBColor(180, 180, 180),
                )))
                .map_err(|e| e.to_string())?;
        }
        for (i, (label, pts)) in curves.iter().enumerate() {
            let c = palette(i);
            chart
                .draw_series(std::iter::once(PathElement::new(
                    pts.clone(),
                    c.stroke_width(2),
                )))
                .map_err(|e| e.to_string())?
                .label(label.as_str())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2))
                });
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .label_font(("sans-serif", 15))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()
            .map_err(|e| e.to_string())?;
        root.present().map_err(|e| e.to_string())
    })
}

/// Grouped bars: `groups` (x categories) × `series` (one colour each), `values[s][g]`.
pub fn write_bars(
    path: &Path,
    title: &str,
    y_label: &str,
    groups: &[String],
    series: &[(String, Vec<f64>)],
) -> Result<(), PlotError> {
    let ymax = series
        .iter()
        .flat_map(|s| s.1.iter())
        .cloned()
        .filter(|v| v.is_finite())
        .fold(0.0, f64::max)
        .max(1e-12)
        * 1.15;
    let ng = groups.len().max(1) as f64;
    let ns = series.len().max(1) as f64;
    write_rendered(path, |buf| {
        let root = BitMapBackend::with_buffer(buf, (WIDTH, HEIGHT)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 20))
            .margin(20)
            .x_label_area_size(60)
            .y_label_area_size(70)
            .build_cartesian_2d(0.0..ng, 0.0..ymax)
            .map_err(|e| e.to_string())?;
        let labels = groups.to_vec();
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(groups.len().max(1) * 2 + 1)
            .x_label_formatter(&|v| {
                let k = v.floor() as usize;
                if (v - v.floor() - 0.5).abs() < 0.01 && k < labels.len() {
                    labels[k].clone()
                } else {
                    String::new()
                }
            })
            .y_desc(y_label)
            .label_style(("sans-serif", 14))
            .axis_desc_style(("sans-serif", 17))
            .draw()
            .map_err(|e| e.to_string())?;
        for (si, (label, vals)) in series.iter().enumerate() {
            let c = palette(si);
            let w = 0.8 / ns;
            chart
                .draw_series(vals.iter().enumerate().filter(|(_, v)| v.is_finite()).map(
                    |(g, &v)| {
                        let x0 = g as f64 + 0.1 + w * si as f64;
                        Rectangle::new([(x0, 0.0), (x0 + w * 0.95, v)], c.filled())
                    },
                ))
                .map_err(|e| e.to_string())?
                .label(label.as_str())
                .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 15, y + 5)], c.filled()));
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .label_font(("sans-serif", 15))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()
            .map_err(|e| e.to_string())?;
        root.present().map_err(|e| e.to_string())
    })
}

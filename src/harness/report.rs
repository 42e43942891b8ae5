//! Overlay plots of compared histories (PNG, [`crate::io::plot`]).

use super::cases::{Case, Code};
use super::history::History;
use super::HarnessError;
use crate::io::plot::{write_line_plot, LinePlot, Series};
use std::path::Path;

fn series(label: String, h: &History, column: &str) -> Option<Series> {
    let y = h.column(column)?;
    Some(Series {
        label,
        x: h.time.iter().map(|t| t * 1e3).collect(),
        y,
    })
}

/// Writes `<column>.png` (our history over the references', all seeds) and, for deterministic
/// cases, `<column>_diff.png` (`(ours − ref)/max|ref|` against time) into `dir`.
pub fn plots(
    case: &Case,
    dir: &Path,
    ours: &[History],
    refs: &[(Code, Vec<History>)],
) -> Result<usize, HarnessError> {
    std::fs::create_dir_all(dir).map_err(|source| HarnessError::Write {
        path: dir.to_path_buf(),
        source,
    })?;
    let seeds = case.seeds();
    let tag = |k: usize| {
        if seeds.len() > 1 {
            format!(" seed {}", seeds[k])
        } else {
            String::new()
        }
    };
    let mut n = 0;
    for col in &case.columns {
        let compared = case
            .references
            .iter()
            .any(|r| r.checks.iter().any(|c| c.column == col.name));
        if !compared {
            continue;
        }
        let mut s: Vec<Series> = Vec::new();
        for (k, h) in ours.iter().enumerate() {
            s.extend(series(format!("sandrubber{}", tag(k)), h, &col.name));
        }
        for (code, hs) in refs {
            for (k, h) in hs.iter().enumerate() {
                s.extend(series(format!("{}{}", code.name(), tag(k)), h, &col.name));
            }
        }
        if s.len() < 2 {
            continue;
        }
        let title = format!("{} ({}): {}", case.title, case.id, col.name);
        write_line_plot(
            &dir.join(format!("{}.png", col.name)),
            &LinePlot {
                title: &title,
                x_label: "time [ms]",
                y_label: &col.label,
                series: &s,
            },
        )?;
        n += 1;
        if seeds.len() == 1 {
            let mut d = Vec::new();
            for (code, hs) in refs {
                let (Some(o), Some(r)) = (ours.first(), hs.first()) else {
                    continue;
                };
                let (Some(co), Some(cr)) = (o.index(&col.name), r.index(&col.name)) else {
                    continue;
                };
                let scale = r.rows.iter().map(|x| x[cr].abs()).fold(0.0, f64::max);
                let (mut x, mut y) = (Vec::new(), Vec::new());
                for (k, step) in r.steps.iter().enumerate() {
                    if let Ok(j) = o.steps.binary_search(step) {
                        x.push(r.time[k] * 1e3);
                        y.push(if scale > 0.0 {
                            (o.rows[j][co] - r.rows[k][cr]) / scale
                        } else {
                            0.0
                        });
                    }
                }
                d.push(Series {
                    label: format!("sandrubber − {}", code.name()),
                    x,
                    y,
                });
            }
            if !d.is_empty() {
                let title = format!("{}: (ours − reference) / max|reference|", col.name);
                write_line_plot(
                    &dir.join(format!("{}_diff.png", col.name)),
                    &LinePlot {
                        title: &title,
                        x_label: "time [ms]",
                        y_label: "relative difference",
                        series: &d,
                    },
                )?;
                n += 1;
            }
        }
    }
    Ok(n)
}

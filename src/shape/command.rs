//! The `shapes` subcommand: build the templates of a shape source and write what a user needs to
//! judge them.
//!
//! Files written into the output folder (all atomically):
//! - `shapes.csv`: one row per template: name, sphere count, smallest and largest sphere radius
//!   (over the equivalent diameter), source equivalent diameter (m), semi-axes, elongation `b/a`,
//!   flatness `c/b`, sphericity, convexity, volume error, surface error mean and max (over the
//!   equivalent radius); the same table is returned for printing;
//! - `templates.json`: the templates themselves (dimensionless, see [`super::library`]);
//! - `meshes.vtp` (the surfaces, cell field `template`) and `clumps.vtu` (sphere centres with
//!   fields `radius` and `template`), both at the source size in metres with template `k` shifted
//!   by `k` times 1.5 largest diameters along x; `shapes.pvd` opens both in ParaView (Glyph
//!   filter on the clumps: Sphere, Scale Array = radius, scale factor 2; the mesh with opacity
//!   0.4 shows the fit);
//! - `sphere_counts.png`: histogram of sphere counts.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use super::error::ShapeError;
use super::library::{library, meshes, ShapeSource, Template};
use super::stats::volume_moments;
use crate::io::atomic::write_atomic;
use crate::io::plot::{write_line_plot, LinePlot, Series};
use crate::io::vtk::{write_points_vtu, write_polys_vtp, Field, PvdSeries};

/// What the subcommand was asked to do.
#[derive(Debug, Clone)]
pub struct Options {
    /// The shapes.
    pub source: ShapeSource,
    /// Bubble-packing ratio.
    pub ratio: f64,
    /// Bubble-packing distance, degrees.
    pub distance: f64,
    /// Template cache (None: no cache).
    pub cache_dir: Option<PathBuf>,
    /// Output folder (created if missing).
    pub out: PathBuf,
}

/// What the subcommand produced.
#[derive(Debug, Clone)]
pub struct Report {
    /// The templates, in source order.
    pub templates: Vec<Template>,
    /// The printed table (the CSV's columns, aligned) and a summary line.
    pub table: String,
    /// Wall time of the template library (packing or cache), s.
    pub library_seconds: f64,
}

/// Builds the templates and writes the files of the module docs.
pub fn run(o: &Options) -> Result<Report, ShapeError> {
    let t0 = Instant::now();
    let templates = library(&o.source, o.ratio, o.distance, o.cache_dir.as_deref())?;
    let library_seconds = t0.elapsed().as_secs_f64();
    let shapes = meshes(&o.source)?;
    // The folder only once the inputs are known to be good: a refused run leaves nothing.
    std::fs::create_dir_all(&o.out).map_err(|source| {
        ShapeError::Write(crate::io::atomic::IoError::Create {
            path: o.out.clone(),
            source,
        })
    })?;

    let header = [
        "name",
        "spheres",
        "r_min",
        "r_max",
        "source_diameter_m",
        "a",
        "b",
        "c",
        "elongation",
        "flatness",
        "sphericity",
        "convexity",
        "volume_error",
        "surface_error_mean",
        "surface_error_max",
    ];
    let rows: Vec<Vec<String>> = templates
        .iter()
        .map(|t| {
            let (rmin, rmax) = t.spheres.iter().fold((f64::INFINITY, 0.0f64), |(a, b), s| {
                (a.min(s.1), b.max(s.1))
            });
            vec![
                t.name.clone(),
                t.spheres.len().to_string(),
                format!("{rmin:.4}"),
                format!("{rmax:.4}"),
                format!("{:.4e}", t.source_diameter),
                format!("{:.4}", t.stats.semi_axes[0]),
                format!("{:.4}", t.stats.semi_axes[1]),
                format!("{:.4}", t.stats.semi_axes[2]),
                format!("{:.3}", t.stats.elongation),
                format!("{:.3}", t.stats.flatness),
                format!("{:.3}", t.stats.sphericity),
                format!("{:.3}", t.stats.convexity),
                format!("{:.4}", t.volume_error),
                format!("{:.4}", t.surface_error_mean),
                format!("{:.4}", t.surface_error_max),
            ]
        })
        .collect();
    let mut csv = header.join(",") + "\n";
    for r in &rows {
        csv.push_str(&r.join(","));
        csv.push('\n');
    }
    write_atomic(&o.out.join("shapes.csv"), csv.as_bytes())?;
    let json = serde_json::to_vec_pretty(&templates).unwrap_or_default();
    write_atomic(&o.out.join("templates.json"), &json)?;

    let table = format_table(&header, &rows, &templates, o);
    write_vtk(&o.out, &templates, &shapes)?;
    write_histogram(&o.out.join("sphere_counts.png"), &templates, o)?;
    Ok(Report {
        templates,
        table,
        library_seconds,
    })
}

fn format_table(
    header: &[&str],
    rows: &[Vec<String>],
    templates: &[Template],
    o: &Options,
) -> String {
    let widths: Vec<usize> = (0..header.len())
        .map(|k| {
            rows.iter()
                .map(|r| r[k].chars().count())
                .chain([header[k].len()])
                .max()
                .unwrap_or(0)
        })
        .collect();
    let mut s = format!(
        "bubble packing ratio {} distance {}°; lengths over the equivalent diameter, errors \
         relative (volume: to the mesh volume; surface: vertex distance to the clump over the \
         equivalent radius)\n",
        o.ratio, o.distance
    );
    let line = |cells: Vec<&str>| -> String {
        cells
            .iter()
            .zip(&widths)
            .map(|(c, w)| format!("{c:>w$}"))
            .collect::<Vec<_>>()
            .join("  ")
    };
    s.push_str(&line(header.to_vec()));
    s.push('\n');
    for r in rows {
        s.push_str(&line(r.iter().map(|x| x.as_str()).collect()));
        s.push('\n');
    }
    let mut counts: Vec<usize> = templates.iter().map(|t| t.spheres.len()).collect();
    counts.sort_unstable();
    if let (Some(&lo), Some(&hi)) = (counts.first(), counts.last()) {
        let n = counts.len() as f64;
        let mean = counts.iter().sum::<usize>() as f64 / n;
        let verr = templates.iter().map(|t| t.volume_error).sum::<f64>() / n;
        let serr = templates.iter().map(|t| t.surface_error_mean).sum::<f64>() / n;
        let _ = writeln!(
            s,
            "{} templates: spheres min {lo}, median {}, mean {mean:.1}, max {hi}; mean volume \
             error {verr:.4}, mean surface error {serr:.4}",
            counts.len(),
            counts[counts.len() / 2]
        );
    }
    s
}

fn write_vtk(
    dir: &Path,
    templates: &[Template],
    shapes: &[super::library::NamedMesh],
) -> Result<(), ShapeError> {
    let step = 1.5
        * templates
            .iter()
            .map(|t| t.source_diameter)
            .fold(0.0, f64::max);
    let mut points = Vec::new();
    let mut polys = Vec::new();
    let mut poly_id = Vec::new();
    let mut centres = Vec::new();
    let mut radius = Vec::new();
    let mut sphere_id = Vec::new();
    for (k, (t, s)) in templates.iter().zip(shapes).enumerate() {
        let shift = nalgebra::Vector3::new(k as f64 * step, 0.0, 0.0);
        let (_, centroid, _) = volume_moments(&s.mesh);
        let base = points.len() as u32;
        points.extend(s.mesh.vertices.iter().map(|v| {
            let p = v - centroid + shift;
            [p.x, p.y, p.z]
        }));
        for tri in &s.mesh.triangles {
            polys.push(tri.iter().map(|i| i + base).collect::<Vec<u32>>());
            poly_id.push(k as i64);
        }
        let d = t.source_diameter;
        for (c, r) in &t.spheres {
            let p = c * d + shift;
            centres.push([p.x, p.y, p.z]);
            radius.push(r * d);
            sphere_id.push(k as i64);
        }
    }
    write_polys_vtp(
        &dir.join("meshes.vtp"),
        &points,
        &polys,
        &[Field::int("template", poly_id)],
    )?;
    write_points_vtu(
        &dir.join("clumps.vtu"),
        &centres,
        &[
            Field::scalar("radius", radius),
            Field::int("template", sphere_id),
        ],
    )?;
    let mut pvd = PvdSeries::new(&dir.join("shapes.pvd"));
    pvd.add(0.0, 0, "meshes", "meshes.vtp");
    pvd.add(0.0, 1, "clumps", "clumps.vtu");
    pvd.write()?;
    Ok(())
}

/// Sphere-count histogram, bars of width 1 drawn as a step line.
fn write_histogram(path: &Path, templates: &[Template], o: &Options) -> Result<(), ShapeError> {
    let max = templates.iter().map(|t| t.spheres.len()).max().unwrap_or(0);
    let mut freq = vec![0usize; max + 2];
    for t in templates {
        freq[t.spheres.len()] += 1;
    }
    let (mut x, mut y) = (vec![0.5], vec![0.0]);
    for (n, &f) in freq.iter().enumerate().skip(1) {
        x.extend([n as f64 - 0.5, n as f64 + 0.5]);
        y.extend([f as f64, f as f64]);
    }
    x.push(max as f64 + 1.5);
    y.push(0.0);
    let title = format!(
        "Spheres per grain: {} templates, ratio {}, distance {}°",
        templates.len(),
        o.ratio,
        o.distance
    );
    write_line_plot(
        path,
        &LinePlot {
            title: &title,
            x_label: "spheres per clump",
            y_label: "templates",
            series: &[Series {
                label: "count".into(),
                x,
                y,
            }],
        },
    )?;
    Ok(())
}

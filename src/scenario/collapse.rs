//! Column collapse (paper §3.3, Fig. 12): a column of grains is deposited in a frictionless
//! cylinder standing on a frictional floor; the cylinder is removed and the grains spread into a
//! heap. The angle of repose is the slope of a straight line fitted to the heap surface.
//!
//! Heap surface: the floor is cut into rings of width one mean diameter about the column's
//! axis; in each ring the surface height is the highest sphere top `z + r`. The line `z(ρ)` is
//! fitted by least squares over the rings between 15 % and 85 % of the heap radius (the last ring
//! holding a sphere), leaving out the rounded crest and the thin toe; repose angle
//! `φ = atan(−slope)`.

use crate::io::config;
use crate::io::plot::{self, LinePlot, Series};
use std::fmt::Write as _;
use std::path::Path;

/// Settings.
#[derive(Debug, Clone)]
pub struct Options {
    /// Grain–grain and grain–floor friction.
    pub mu: f64,
    pub spheres: usize,
    pub seed: u64,
    /// Column radius (m).
    pub column_radius: f64,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            mu: 0.55,
            spheres: 800,
            seed: 1,
            column_radius: 4e-3,
        }
    }
}

/// Outcome.
#[derive(Debug, Clone)]
pub struct Heap {
    pub angle_deg: f64,
    /// Ring centres and surface heights.
    pub profile: Vec<(f64, f64)>,
    pub fit_range: (f64, f64),
    pub slope: f64,
    pub intercept: f64,
}

fn scenario(o: &Options) -> String {
    let h = 0.7 * o.column_radius; // half-side of the box inscribed in the column
    let height = o.spheres as f64 * 4.2e-9 / (4.0 * h * h) * 2.2 + 2e-3;
    format!(
        r#"
materials = "none"
[simulation]
steps = 1
dt = 7e-6
damping = 0.3
seed = {seed}
[[material]]
name = "grain"
density = 2650
[[material]]
name = "steel"
density = 7850
[[pair]]
materials = ["grain", "grain"]
normal = {{ model = "linear_fixed", kn = 1e3 }}
tangential = {{ model = "coulomb", kappa = 1.125, mu = {mu} }}
[[pair]]
materials = ["grain", "steel"]
normal = {{ model = "linear_fixed", kn = 1e3 }}
tangential = {{ model = "coulomb", kappa = 1.125, mu = {mu} }}
[[material]]
name = "glass"
density = 2500
[[pair]]
materials = ["grain", "glass"]
normal = {{ model = "linear_fixed", kn = 1e3 }}
tangential = {{ model = "coulomb", kappa = 1.125, mu = 0.0 }}
[[wall]]
name = "floor"
material = "steel"
shape = {{ kind = "plane", point = [0, 0, 0], normal = [0, 0, 1] }}
[[wall]]
name = "column"
material = "glass"
shape = {{ kind = "cylinder", base = [0, 0, 0], axis = [0, 0, 1], radius = {rc}, height = {hc} }}
[[generate]]
kind = "random_spheres"
count = {n}
radius_min = 0.45e-3
radius_max = 0.55e-3
material = "grain"
region = {{ min = [{mh}, {mh}, 0], max = [{h}, {h}, {height}] }}
"#,
        seed = o.seed,
        mu = o.mu,
        rc = o.column_radius,
        hc = height * 1.5,
        n = o.spheres,
        mh = -h,
        h = h,
        height = height
    )
}

/// Runs the collapse and measures the heap.
pub fn run_collapse(o: &Options) -> Heap {
    run_collapse_with(o, None).expect("no output requested")
}

/// Runs the collapse; with `vtk`, writes the column before release and the final heap as a
/// ParaView series into that folder.
pub fn run_collapse_with(
    o: &Options,
    vtk: Option<&Path>,
) -> Result<Heap, crate::io::output::OutputError> {
    crate::parallel::on_worker(|| collapse_here(o, vtk))
}

/// [`run_collapse_with`] on the calling thread.
fn collapse_here(o: &Options, vtk: Option<&Path>) -> Result<Heap, crate::io::output::OutputError> {
    let mut w = config::from_str(&scenario(o), "collapse (built in)", Path::new("."))
        .expect("built-in scenario is valid")
        .world;
    for v in w.state.bodies.vel.iter_mut() {
        v.z = -0.3;
    }
    w.state.update_all_members();
    // Deposit in the column (damping 0.3: see tests/deposition.rs), then remove the column.
    for _ in 0..40_000 {
        w.step();
    }
    let mut pvd = vtk.map(|d| crate::io::vtk::PvdSeries::new(&d.join("series.pvd")));
    let mut frame =
        |w: &crate::engine::world::World, k: usize| -> Result<(), crate::io::output::OutputError> {
            if let (Some(d), Some(p)) = (vtk, pvd.as_mut()) {
                for (part, (name, file)) in crate::io::output::write_frame(w, &d.join("vtk"), k)?
                    .iter()
                    .enumerate()
                {
                    p.add(w.time, part as u32, name, &format!("vtk/{file}"));
                }
                p.write()?;
            }
            Ok(())
        };
    w.compute_forces();
    frame(&w, 0)?;
    w.integrate();
    w.walls.truncate(1);
    w.rebuild_lists();
    w.params.damping = 0.7;
    for k in 0..150_000 {
        w.step();
        if k % 5000 == 4999 && w.kinetic_energy() < 1e-10 {
            break;
        }
    }
    w.compute_forces();
    frame(&w, 1)?;
    Ok(measure(&w))
}

fn measure(w: &crate::engine::world::World) -> Heap {
    let sp = &w.state.spheres;
    let d = 2.0 * sp.radius.iter().sum::<f64>() / sp.len() as f64;
    let mut bins: Vec<f64> = Vec::new();
    for (p, r) in sp.pos.iter().zip(&sp.radius) {
        if p.z < 0.0 {
            continue;
        }
        let rho = (p.x * p.x + p.y * p.y).sqrt();
        let k = (rho / d) as usize;
        if bins.len() <= k {
            bins.resize(k + 1, f64::NAN);
        }
        let top = p.z + r;
        if bins[k].is_nan() || top > bins[k] {
            bins[k] = top;
        }
    }
    let profile: Vec<(f64, f64)> = bins
        .iter()
        .enumerate()
        .filter(|(_, h)| h.is_finite())
        .map(|(k, h)| ((k as f64 + 0.5) * d, *h))
        .collect();
    let rmax = profile.last().map(|p| p.0).unwrap_or(0.0);
    let (a, b) = (0.15 * rmax, 0.85 * rmax);
    let (xs, ys): (Vec<f64>, Vec<f64>) = profile
        .iter()
        .filter(|(x, _)| *x >= a && *x <= b)
        .cloned()
        .unzip();
    // Too few rings to fit (a heap a few grains wide): NaN, never a made-up angle.
    let (slope, intercept) = crate::analysis::fit::line(&xs, &ys).unwrap_or((f64::NAN, f64::NAN));
    Heap {
        angle_deg: (-slope).atan().to_degrees(),
        profile,
        fit_range: (a, b),
        slope,
        intercept,
    }
}

/// Runs and writes `profile.csv`, `collapse.png`, `summary.txt` and `series.pvd` (column before
/// release, final heap).
pub fn run(o: &Options, dir: &Path) -> Result<String, crate::io::output::OutputError> {
    let heap = run_collapse_with(o, Some(dir))?;
    let mut csv = String::from("radius_m,surface_height_m\n");
    for (x, h) in &heap.profile {
        writeln!(csv, "{x:e},{h:e}").ok();
    }
    crate::io::atomic::write_atomic(&dir.join("profile.csv"), csv.as_bytes())?;
    let series = vec![
        Series {
            label: "heap surface (highest sphere top per ring)".into(),
            x: heap.profile.iter().map(|p| p.0 * 1e3).collect(),
            y: heap.profile.iter().map(|p| p.1 * 1e3).collect(),
        },
        Series {
            label: format!("fit: repose angle {:.1}°", heap.angle_deg),
            x: vec![heap.fit_range.0 * 1e3, heap.fit_range.1 * 1e3],
            y: vec![
                (heap.intercept + heap.slope * heap.fit_range.0) * 1e3,
                (heap.intercept + heap.slope * heap.fit_range.1) * 1e3,
            ],
        },
    ];
    plot::write_line_plot(
        &dir.join("collapse.png"),
        &LinePlot {
            title: &format!("Column collapse, μ = {}", o.mu),
            x_label: "distance from the axis (mm)",
            y_label: "surface height (mm)",
            series: &series,
        },
    )
    .map_err(|e| crate::io::output::OutputError::Write {
        path: dir.join("collapse.png"),
        source: std::io::Error::other(e.to_string()),
    })?;
    let t = format!(
        "{} spheres, μ = {}: angle of repose {:.2}° (line fitted over {:.1}–{:.1} mm from the axis)\n",
        o.spheres,
        o.mu,
        heap.angle_deg,
        heap.fit_range.0 * 1e3,
        heap.fit_range.1 * 1e3
    );
    crate::io::atomic::write_atomic(&dir.join("summary.txt"), t.as_bytes())?;
    Ok(t)
}

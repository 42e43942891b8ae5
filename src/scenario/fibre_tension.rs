//! Uniaxial tension of one rubber fibre (paper §3.2, Fig. 11): a 1 × 1 × 4 mm fibre of 7 spheres,
//! bottom sphere fixed, top sphere pulled at constant velocity to a target strain. Reports force
//! against elongation, the fitted axial stiffness and the apparent Young's modulus
//! `E = (F/A)/(Δl/l0)` with `A = 1 mm²` (the fibre's section) and `l0 = 4 mm`, for each treatment
//! of the linear contact between bonded spheres, against the analytic chain of 6 springs.

use crate::engine::state::dof;
use crate::engine::Vec3;
use crate::io::config;
use crate::io::output::{self, OutputError};
use crate::io::plot::{self, LinePlot, Series};
use crate::io::vtk::PvdSeries;
use crate::physics::bond::parallel_bond::{LinearPart, Section};
use std::fmt::Write as _;
use std::path::Path;

/// Settings of the test.
#[derive(Debug, Clone)]
pub struct Options {
    pub strain: f64,
    pub velocity: f64,
    pub parts: Vec<LinearPart>,
}

/// Result of one pull.
#[derive(Debug, Clone)]
pub struct Pull {
    pub part: LinearPart,
    pub elongation: Vec<f64>,
    pub force: Vec<f64>,
    pub stiffness: f64,
    pub analytic: f64,
    pub youngs_modulus: f64,
}

fn part_name(p: LinearPart) -> &'static str {
    match p {
        LinearPart::Compression => "compression",
        LinearPart::Bilateral => "bilateral",
        LinearPart::None => "none",
    }
}

const LENGTH: f64 = 4e-3;
const SECTION: f64 = 1e-6;

fn scenario(part: LinearPart) -> String {
    format!(
        r#"
[simulation]
steps = 1
damping = 0.7
gravity = [0, 0, 0]
[bond]
kn_bar = 9e8
ks_bar = 9e8
linear_part = "{}"
[[fibre]]
material = "rubber"
centre = [0, 0, 2.5e-3]
direction = [0, 0, 1]
length = "4 mm"
width = "1 mm"
"#,
        part_name(part)
    )
}

/// Runs one pull; writes VTK frames into `vtk_dir` when given.
pub fn pull(opts: &Options, part: LinearPart, vtk_dir: Option<&Path>) -> Result<Pull, OutputError> {
    let mut w = config::from_str(&scenario(part), "fibre-tension (built in)", Path::new("."))
        .expect("built-in scenario is valid")
        .world;
    let last = w.state.bodies.len() - 1;
    w.state.bodies.blocked[0] = dof::ALL;
    w.state.bodies.blocked[last] = dof::ALL;
    w.state.bodies.vel[last] = Vec3::new(0.0, 0.0, opts.velocity);
    w.state.update_all_members();
    let dt = w.params.dt;
    let steps = (opts.strain * LENGTH / opts.velocity / dt).ceil() as usize;
    let every = (steps / 200).max(1);
    let mut pvd = vtk_dir.map(|d| PvdSeries::new(&d.join("series.pvd")));
    let (mut el, mut f) = (Vec::new(), Vec::new());
    for k in 0..steps {
        w.compute_forces();
        if k % every == 0 || k + 1 == steps {
            el.push(w.state.bodies.pos[last].z - w.state.bodies.pos0[last].z);
            f.push(-w.state.bodies.force[last].z);
        }
        if let (Some(d), Some(p)) = (vtk_dir, pvd.as_mut()) {
            if k % (steps / 10).max(1) == 0 || k + 1 == steps {
                let frame = p.entries().len() / 4;
                for (part_no, (name, file)) in output::write_frame(&w, &d.join("vtk"), frame)?
                    .iter()
                    .enumerate()
                {
                    p.add(w.time, part_no as u32, name, &format!("vtk/{file}"));
                }
                p.write()?;
            }
        }
        w.integrate();
    }
    // Fit over the second half (the first steps carry the start-up transient).
    let h = el.len() / 2;
    let (xs, ys) = (&el[h..], &f[h..]);
    let k = crate::analysis::fit::line(xs, ys).map_or(f64::NAN, |(slope, _)| slope);
    let sec = Section::new(&w.bonds.params, 0.5e-3, 0.5e-3);
    let kb = w.bonds.params.kn_bar * sec.area;
    let law = w.materials.law(1, 1).expect("rubber pair");
    let kc = law.birth(0.5e-3, Some(0.5e-3)).kn;
    let link = match part {
        LinearPart::Bilateral => kb + kc,
        _ => kb,
    };
    Ok(Pull {
        part,
        elongation: el,
        force: f,
        stiffness: k,
        analytic: link / 6.0,
        youngs_modulus: k * LENGTH / SECTION,
    })
}

/// Runs the test for every requested treatment and writes `tension.csv`, `tension.png`, VTK of
/// the first, and returns a summary table.
pub fn run(opts: &Options, dir: &Path) -> Result<String, OutputError> {
    let mut pulls = Vec::new();
    for (k, &p) in opts.parts.iter().enumerate() {
        let vtk = (k == 0).then(|| dir.to_path_buf());
        pulls.push(pull(opts, p, vtk.as_deref())?);
    }
    let mut csv = String::from("linear_part,elongation_m,force_N,strain,stress_Pa\n");
    for p in &pulls {
        for (x, f) in p.elongation.iter().zip(&p.force) {
            writeln!(
                csv,
                "{},{x:e},{f:e},{:e},{:e}",
                part_name(p.part),
                x / LENGTH,
                f / SECTION
            )
            .ok();
        }
    }
    crate::io::atomic::write_atomic(&dir.join("tension.csv"), csv.as_bytes())?;
    let series: Vec<Series> = pulls
        .iter()
        .map(|p| Series {
            label: format!(
                "linear part: {} (k = {:.1} N/m)",
                part_name(p.part),
                p.stiffness
            ),
            x: p.elongation.iter().map(|x| x * 1e3).collect(),
            y: p.force.iter().map(|f| f * 1e3).collect(),
        })
        .collect();
    plot::write_line_plot(
        &dir.join("tension.png"),
        &LinePlot {
            title: "Uniaxial tension of one 1×1×4 mm rubber fibre (7 spheres, 6 bonds)",
            x_label: "elongation (mm)",
            y_label: "force (mN)",
            series: &series,
        },
    )
    .map_err(|e| OutputError::Write {
        path: dir.join("tension.png"),
        source: std::io::Error::other(e.to_string()),
    })?;
    let mut t = String::new();
    writeln!(
        t,
        "{:<12} {:>12} {:>12} {:>9} {:>14}",
        "linear part", "k (N/m)", "analytic", "error", "apparent E"
    )
    .ok();
    for p in &pulls {
        writeln!(
            t,
            "{:<12} {:>12.3} {:>12.3} {:>8.2e} {:>10.3} MPa",
            part_name(p.part),
            p.stiffness,
            p.analytic,
            p.stiffness / p.analytic - 1.0,
            p.youngs_modulus / 1e6
        )
        .ok();
    }
    crate::io::atomic::write_atomic(&dir.join("summary.txt"), t.as_bytes())?;
    Ok(t)
}

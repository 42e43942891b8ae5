//! `diagnose`: what is missing from the model, given one or several measurements; and the runs it
//! needs (baseline, re-tunable parameters, candidate effects, every one on the same packing
//! seeds), made in parallel and cached by [`super::lab::simulate`]. The statistics are in
//! [`crate::analysis::diagnose`].

use super::config::ShearConfig;
use super::lab::{self, SimCurve};
use crate::analysis::diagnose::{self as dg, Diagnosis, Inputs, Probe};
use crate::io::measurement::Measurement;
use crate::physics::effects::Effect;
use rayon::prelude::*;
use std::path::{Path, PathBuf};

/// Effect values of one run (name, SI value).
pub type Values = Vec<(String, f64)>;

/// One run: configuration, effect values, packing seed.
pub type Job = (ShearConfig, Values, u64);

/// A line of progress (runs finish in parallel, so this is a plain `Fn`).
pub type Log<'a> = &'a (dyn Fn(&str) + Sync);

/// What to run.
pub struct Plan<'a> {
    pub model: &'a ShearConfig,
    pub registry: &'a [&'static Effect],
    /// Candidate effects with their probe values (SI).
    pub candidates: Vec<(&'static Effect, f64)>,
    /// Re-tunable model parameters (from [`crate::physics::effects::parameters::PARAMETERS`]).
    pub tune: Vec<&'static Effect>,
    pub seeds: Vec<u64>,
    pub base: &'a Path,
    pub cache: Option<&'a Path>,
    pub log: Log<'a>,
}

/// The default probe value of a candidate: the middle of its range on its own scale (the
/// geometric mean for log-scale parameters) — a value at which a present effect shows clearly;
/// the response is used as a direction, so its size matters only through linearity.
pub fn default_probe(e: &Effect) -> f64 {
    let (lo, hi) = e.range;
    if e.log_scale && lo > 0.0 {
        (lo * hi).sqrt()
    } else {
        0.5 * (lo + hi)
    }
}

/// The value of a re-tunable parameter in `model` (its default when not set).
pub fn parameter_value(model: &ShearConfig, e: &Effect) -> f64 {
    model
        .active
        .iter()
        .find(|a| a.effect.name == e.name)
        .map(|a| a.value)
        .unwrap_or(e.default)
}

/// The perturbed value of a re-tunable parameter at value `v`: `v` plus its stated plausible
/// range ([`crate::physics::effects::parameters::prior_step`]), or minus it when that leaves the
/// parameter's range.
pub fn tune_step(e: &Effect, v: f64) -> f64 {
    let h = crate::physics::effects::parameters::prior_step(e, v);
    if v + h > e.range.1 {
        v - h
    } else {
        v + h
    }
}

/// The lower probe of a candidate, as an amount: a third of the way from its off to its (upper)
/// probe value (for a strength, three times the probe).
pub const LOW_PROBE: f64 = 1.0 / 3.0;

/// How far past the upper probe a candidate's 1-D fit may extrapolate its response, in amounts
/// (the effect's range may stop it sooner). Five probes: the top of the range for rolling
/// resistance probed at 0.2; a strength down to a fifth of its probe.
pub const FIT_REACH: f64 = 5.0;

/// Runs `jobs` (configuration, effect values, seed) in parallel, in order.
pub fn run_batch(
    jobs: &[Job],
    registry: &[&'static Effect],
    base: &Path,
    cache: Option<&Path>,
    log: Log,
) -> Result<Vec<SimCurve>, String> {
    jobs.par_iter()
        .map(|(cfg, eff, seed)| {
            let e: Vec<(&str, f64)> = eff.iter().map(|(n, v)| (n.as_str(), *v)).collect();
            let what = if e.is_empty() {
                "baseline".to_string()
            } else {
                e.iter()
                    .map(|(n, v)| format!("{n} = {v:.4e}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            };
            let t = std::time::Instant::now();
            let (s, _) = lab::run_model(cfg, registry, &e, *seed, base, cache, &mut |_, _| {})
                .map_err(|m| format!("{what}, seed {seed}: {m}"))?;
            log(&format!(
                "  {:.0} kPa, {what}, seed {seed}: {:.1} s",
                cfg.loading.normal_stress.0 * 1e-3,
                t.elapsed().as_secs_f64()
            ));
            Ok(s)
        })
        .collect()
}

/// The field evidence of one run at its last frame.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Fields {
    pub label: String,
    pub folder: PathBuf,
    /// Mean rotation angle of the bodies since the start of the shear (rad).
    pub mean_rotation: f64,
    /// Coordination number (body pairs in contact ×2 / bodies).
    pub coordination: f64,
    /// Shear-band width: the height over which the bodies' displacement along the shear goes
    /// from 90 % to 10 % of the lower ring's (m), from the profile over height.
    pub band_width: f64,
}

/// One run with its VTK series (`series.pvd`, `vtk/`) written into `dir`, and its field summary
/// at the last frame.
pub fn evidence_run(
    cfg: &ShearConfig,
    effects: &[(&str, f64)],
    registry: &[&'static Effect],
    base: &Path,
    dir: &Path,
    label: &str,
) -> Result<Fields, String> {
    let mut cfg = cfg.clone();
    for &(n, v) in effects {
        cfg.set_effect(registry, n, v)?;
    }
    let cfg = cfg.with_grain_effects();
    let materials = crate::io::config::materials("table1", base).map_err(|e| e.to_string())?;
    let shapes = super::grain_shapes(&cfg, base)?;
    std::fs::create_dir_all(dir.join("vtk")).map_err(|e| format!("{}: {e}", dir.display()))?;
    let mut pvd = crate::io::vtk::PvdSeries::new(&dir.join("series.pvd"));
    let vtk_dir = dir.join("vtk");
    let mut start: Option<Vec<nalgebra::UnitQuaternion<f64>>> = None;
    let mut fields = None;
    let mut frame = |w: &crate::engine::world::World, k: usize| -> Result<(), String> {
        let parts = crate::io::output::write_frame(w, &vtk_dir, k).map_err(|e| e.to_string())?;
        for (part, (name, file)) in parts.iter().enumerate() {
            pvd.add(w.time, part as u32, name, &format!("vtk/{file}"));
        }
        pvd.write().map_err(|e| e.to_string())?;
        let b = &w.state.bodies;
        let s0 = start.get_or_insert_with(|| b.ori.clone());
        fields = Some(summarise(w, s0));
        Ok(())
    };
    super::run(&cfg, &shapes, &materials, &mut |_, _| {}, &mut frame)?;
    let (mean_rotation, coordination, band_width) = fields.unwrap_or((0.0, 0.0, 0.0));
    Ok(Fields {
        label: label.into(),
        folder: dir.to_path_buf(),
        mean_rotation,
        coordination,
        band_width,
    })
}

/// (mean rotation since `ori0`, coordination, shear-band width) of a world.
fn summarise(
    w: &crate::engine::world::World,
    ori0: &[nalgebra::UnitQuaternion<f64>],
) -> (f64, f64, f64) {
    let b = &w.state.bodies;
    let n = b.len().min(ori0.len());
    let rot = (0..n)
        .map(|k| (b.ori[k] * ori0[k].inverse()).angle())
        .sum::<f64>()
        / n.max(1) as f64;
    // Horizontal displacement of every body since its start; the shear direction is that of
    // the lower half's mean (the lower ring carries it).
    let disp: Vec<(f64, nalgebra::Vector3<f64>)> = (0..b.len())
        .map(|k| {
            let d = b.pos[k] - b.pos0[k];
            (b.pos[k].z, nalgebra::Vector3::new(d.x, d.y, 0.0))
        })
        .collect();
    let band = shear_band_width(&disp);
    (rot, w.coordination(), band)
}

/// Shear-band width from (height, horizontal displacement) per body: the profile of the
/// displacement along the lower half's mean direction, against height, smoothed by a running
/// mean over a tenth of the bodies (at least two); the width is the height range over which it goes from 90 %
/// to 10 % of the lower half's mean displacement (linear interpolation of the crossings). 0 when
/// the lower half has not moved or there are fewer than 5 bodies.
pub fn shear_band_width(disp: &[(f64, nalgebra::Vector3<f64>)]) -> f64 {
    if disp.len() < 5 {
        return 0.0;
    }
    let mut by_z: Vec<&(f64, nalgebra::Vector3<f64>)> = disp.iter().collect();
    by_z.sort_by(|a, c| a.0.total_cmp(&c.0));
    let half = by_z.len() / 2;
    let lower: nalgebra::Vector3<f64> = by_z[..half]
        .iter()
        .map(|p| p.1)
        .sum::<nalgebra::Vector3<f64>>()
        / half as f64;
    let u_ref = lower.norm();
    if u_ref <= 0.0 {
        return 0.0;
    }
    let dir = lower / u_ref;
    let prof: Vec<(f64, f64)> = by_z.iter().map(|p| (p.0, p.1.dot(&dir) / u_ref)).collect();
    let m = (prof.len() / 10).max(2);
    let smooth: Vec<(f64, f64)> = prof
        .windows(m)
        .map(|wd| {
            (
                wd.iter().map(|p| p.0).sum::<f64>() / m as f64,
                wd.iter().map(|p| p.1).sum::<f64>() / m as f64,
            )
        })
        .collect();
    // The first height (going up) where the profile falls below `level`.
    let cross = |level: f64| -> f64 {
        for w in smooth.windows(2) {
            let ((z0, u0), (z1, u1)) = (w[0], w[1]);
            if u0 >= level && u1 < level {
                return z0 + (z1 - z0) * (u0 - level) / (u0 - u1);
            }
        }
        if smooth[0].1 < level {
            smooth[0].0
        } else {
            smooth[smooth.len() - 1].0
        }
    };
    (cross(0.1) - cross(0.9)).max(0.0)
}

/// A diagnosis with what it was made from.
pub struct Outcome {
    pub diagnosis: Diagnosis,
    /// Per candidate (in the plan's order) and measurement: mean change of the lab features
    /// (values of [`crate::analysis::lab::FEATURES`]) on switching it on at its upper probe.
    pub feature_changes: Vec<Vec<[f64; 8]>>,
    /// Per measurement: the baseline comparison.
    pub baseline: Vec<crate::analysis::lab::Comparison>,
    pub configs: Vec<ShearConfig>,
    /// Per candidate (in the plan's order): its amount axis.
    pub axes: Vec<crate::physics::effects::Axis>,
}

/// Runs (or reuses) every run of the plan on each measurement's conditions and diagnoses.
pub fn diagnose(ms: &[Measurement], plan: &Plan) -> Result<Outcome, String> {
    let n = plan.seeds.len();
    if n < 2 {
        return Err("--seeds: the diagnosis needs at least two packing seeds (the packing spread is estimated from them)".into());
    }
    // The configurations: baseline, each tunable stepped, each candidate on.
    let mut variants: Vec<(String, Values, f64)> = vec![("baseline".into(), vec![], 0.0)];
    for e in &plan.tune {
        let v = parameter_value(plan.model, e);
        let p = tune_step(e, v);
        variants.push((e.name.into(), vec![(e.name.into(), p)], p - v));
    }
    let mut axes = Vec::new();
    for (e, probe) in &plan.candidates {
        let axis = e
            .axis(*probe)
            .map_err(|m| format!("--probe {}: {m}", e.name))?;
        let lo = axis.value(LOW_PROBE);
        variants.push((e.name.into(), vec![(e.name.into(), lo)], LOW_PROBE));
        variants.push((e.name.into(), vec![(e.name.into(), *probe)], 1.0));
        axes.push(axis);
    }
    let mut measured = Vec::new();
    let mut measured_sd = Vec::new();
    let mut per_variant: Vec<Vec<Vec<f64>>> = vec![vec![Vec::new(); n]; variants.len()];
    let mut blocks = Vec::new();
    let mut replicates = Vec::new();
    let mut feature_changes = vec![Vec::new(); plan.candidates.len()];
    let mut baseline = Vec::new();
    let mut configs = Vec::new();
    for m in ms {
        let (curves, cond) = lab::measured_curves(m)?;
        let cfg = lab::config_for(cond, plan.model);
        (plan.log)(&format!(
            "{}: {} runs ({} configurations × {n} seeds)",
            m.manifest.display(),
            variants.len() * n,
            variants.len()
        ));
        let jobs: Vec<_> = variants
            .iter()
            .flat_map(|(_, eff, _)| plan.seeds.iter().map(|&s| (cfg.clone(), eff.clone(), s)))
            .collect();
        let sims = run_batch(&jobs, plan.registry, plan.base, plan.cache, plan.log)?;
        let curve = |k: usize| sims[k].curve(m.area_corrected);
        let base_curves: Vec<_> = (0..n).map(curve).collect();
        let cmp = crate::analysis::lab::compare(
            &curves,
            (m.noise.shear_stress, m.noise.vertical_displacement),
            &base_curves,
        );
        let grid = cmp.grid.clone();
        let sig_m = dg::signature(&cmp.measured.mean, &grid);
        blocks.push(sig_m.len());
        replicates.push(curves.len());
        measured.extend(sig_m);
        let rows = curves
            .iter()
            .map(|c| c.dh.len())
            .min()
            .unwrap_or(grid.len())
            * curves.len();
        measured_sd.extend(dg::signature_noise(
            m.noise.shear_stress,
            m.noise.vertical_displacement,
            rows,
        ));
        for (v, pv) in per_variant.iter_mut().enumerate() {
            for (s, slot) in pv.iter_mut().enumerate() {
                slot.extend(dg::signature(&curve(v * n + s), &grid));
            }
        }
        for (j, fc) in feature_changes.iter_mut().enumerate() {
            let v = 1 + plan.tune.len() + 2 * j + 1;
            let mut d = [0.0; 8];
            for s in 0..n {
                let on = crate::analysis::lab::features(&crate::analysis::lab::resample(
                    &curve(v * n + s),
                    &grid,
                ))
                .values();
                let off = crate::analysis::lab::features(&crate::analysis::lab::resample(
                    &curve(s),
                    &grid,
                ))
                .values();
                for f in 0..8 {
                    d[f] += (on[f] - off[f]) / n as f64;
                }
            }
            fc.push(d);
        }
        baseline.push(cmp);
        configs.push(cfg);
    }
    let probe = |v: usize| Probe {
        name: variants[v].0.clone(),
        step: variants[v].2,
        runs: per_variant[v].clone(),
    };
    let nt = plan.tune.len();
    let inputs = Inputs {
        measured,
        measured_sd,
        baseline: per_variant[0].clone(),
        tunables: (1..=nt).map(probe).collect(),
        candidates: plan
            .candidates
            .iter()
            .enumerate()
            .map(|(j, (e, _))| {
                let v = 1 + nt + 2 * j;
                dg::Candidate {
                    name: e.name.into(),
                    axis: axes[j],
                    lo: LOW_PROBE,
                    hi: 1.0,
                    max: axes[j].reach(e.range).min(FIT_REACH),
                    runs_lo: per_variant[v].clone(),
                    runs_hi: per_variant[v + 1].clone(),
                }
            })
            .collect(),
        blocks,
        replicates,
    };
    Ok(Outcome {
        diagnosis: dg::diagnose(&inputs, plan.seeds[0]),
        feature_changes,
        baseline,
        configs,
        axes,
    })
}

/// The report as text, and `diagnose.csv`, `diagnose.json` written into `dir`.
pub fn write_report(
    dir: &Path,
    ms: &[Measurement],
    plan: &Plan,
    out: &Outcome,
    evidence: &[Fields],
) -> Result<String, String> {
    use std::fmt::Write;
    let d = &out.diagnosis;
    let mut t = String::new();
    let names: Vec<String> = ms
        .iter()
        .map(|m| m.manifest.display().to_string())
        .collect();
    let _ = writeln!(
        t,
        "diagnosis of {} against model '{}' over seeds {:?}: {} signature components (mean τ and vertical displacement over {} bins of horizontal displacement, per measurement), whitened by the combined noise",
        names.join(", "),
        plan.model.name,
        plan.seeds,
        d.components,
        dg::BINS
    );
    let _ = writeln!(
        t,
        "residual χ² {:.2}; ridge re-tuning [{}] (prior: the stated plausible ranges) absorbs {:.0} % of it; model-form χ² {:.2} (prior term included) against the noise quantile {:.2} (95 %, Satterthwaite dof {:.1})",
        d.chi2_total,
        plan.tune.iter().map(|e| e.name).collect::<Vec<_>>().join(", "),
        100.0 * d.absorbed_share,
        d.chi2_model_form,
        d.threshold,
        d.dof
    );
    for r in &d.retune {
        let _ = writeln!(
            t,
            "  ridge re-tune {}: change {:+.4} ({:+.2} plausible ranges)",
            r.name, r.change, r.in_range_units
        );
    }
    let _ = writeln!(
        t,
        "{:<20} {:>8} {:>7} {:>8} {:>12} {:>10} {:>9} {:>10} {:>23}  Δ peak τ kPa / Δ final dv mm at hi (per measurement)",
        "candidate", "share %", "± %", "P(first)", "fitted", "± sd", "χ² after", "visibility", "probes lo / hi",
    );
    let mut csv = String::from(
        "candidate,probe_lo,probe_hi,share,share_sd,p_first,value,value_sd,chi2_after,visibility\n",
    );
    for c in &d.candidates {
        let (j, (_, probe)) = plan
            .candidates
            .iter()
            .enumerate()
            .find(|(_, (e, _))| e.name == c.name)
            .ok_or_else(|| format!("diagnosis: candidate {} is not in the plan", c.name))?;
        let lo = out.axes[j].value(LOW_PROBE);
        let fc: Vec<String> = out.feature_changes[j]
            .iter()
            .map(|f| format!("{:+.1}/{:+.3}", f[0] * 1e-3, f[7] * 1e3))
            .collect();
        let _ = writeln!(
            t,
            "{:<20} {:>8.1} {:>7.1} {:>8.2} {:>12.4e} {:>10.2e} {:>9.2} {:>10.2} {:>11.3e}/{:<11.3e}  {}",
            c.name,
            100.0 * c.share,
            100.0 * c.share_sd,
            c.p_first,
            c.value,
            c.value_sd,
            c.chi2_after,
            c.visibility,
            lo,
            probe,
            fc.join(" ")
        );
        let _ = writeln!(
            csv,
            "{},{lo:e},{probe:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e}",
            c.name, c.share, c.share_sd, c.p_first, c.value, c.value_sd, c.chi2_after, c.visibility
        );
    }
    for tw in &d.twins {
        let _ = writeln!(
            t,
            "twins: {} and {} (cos {:.3} between their responses after removing the re-tunable span): indistinguishable on this data",
            tw.a, tw.b, tw.cos
        );
    }
    for f in evidence {
        let _ = writeln!(
            t,
            "fields {:<28} mean rotation {:.3} rad, coordination {:.2}, shear-band width {:.2} mm  ({})",
            f.label,
            f.mean_rotation,
            f.coordination,
            f.band_width * 1e3,
            f.folder.join("series.pvd").display()
        );
    }
    let _ = writeln!(t, "verdict: {}", d.verdict());
    let io = |e: crate::io::atomic::IoError| e.to_string();
    crate::io::atomic::write_atomic(&dir.join("diagnose.csv"), csv.as_bytes()).map_err(io)?;
    let json = serde_json::json!({ "diagnosis": d, "evidence": evidence });
    crate::io::atomic::write_atomic(
        &dir.join("diagnose.json"),
        serde_json::to_string_pretty(&json)
            .map_err(|e| e.to_string())?
            .as_bytes(),
    )
    .map_err(io)?;
    crate::io::atomic::write_atomic(&dir.join("diagnose.txt"), t.as_bytes()).map_err(io)?;
    Ok(t)
}

#[cfg(test)]
mod tests {
    use super::shear_band_width;
    use nalgebra::Vector3;

    /// A synthetic profile: u = ½·(1 − tanh((z − 14 mm)/1.5 mm)) mm along x, heights 0–20 mm
    /// (2001 bodies). Its 90 %→10 % range is 2·atanh(0.8)·1.5 mm = 3.30 mm (the lower half,
    /// z < 10 mm, has moved 0.999 of 1 mm). The running mean over a tenth of the bodies (a 2 mm
    /// box, variance 0.33 mm²) widens it by √(1 + 0.33/1.85) − 1 ≈ 9 % (1.85 mm² = π²w²/12, the
    /// tanh profile's own variance): hence the tolerance of 12 %.
    #[test]
    fn band_width_of_a_tanh_profile() {
        let disp: Vec<(f64, Vector3<f64>)> = (0..=2000)
            .map(|k| {
                let z = k as f64 * 1e-5;
                let u = 0.5e-3 * (1.0 - ((z - 14e-3) / 1.5e-3).tanh());
                (z, Vector3::new(u, 0.0, 0.0))
            })
            .collect();
        let w = shear_band_width(&disp);
        let exact = 2.0 * 0.8f64.atanh() * 1.5e-3;
        assert!(
            w > exact && w < 1.12 * exact,
            "width {w:e}, exact {exact:e}"
        );
        // Reversed direction (the ring moved the other way) and shuffled order: the same.
        let mut back: Vec<(f64, Vector3<f64>)> = disp.iter().rev().map(|(z, u)| (*z, -u)).collect();
        back.swap(0, 1000);
        assert!((shear_band_width(&back) - w).abs() < 1e-12);
        // No shear: no band.
        let still: Vec<(f64, Vector3<f64>)> =
            (0..10).map(|k| (k as f64, Vector3::zeros())).collect();
        assert_eq!(shear_band_width(&still), 0.0);
    }
}

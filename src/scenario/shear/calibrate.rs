//! `calibrate`: fits an added effect's parameter (and named model parameters) to one or several
//! measurements with argmin — Brent for one parameter, Nelder–Mead for several.
//!
//! Objective (the *curve error*): the whitened RMS of measured − model mean over τ and the
//! vertical displacement jointly, `√(mean over both curves and the grid of [(τ̄ − τm)/στ]² and
//! [(v̄ − vm)/σv]²)`, stacked over the measurements; `τ̄`, `v̄` the model's mean over the seeds, `σ` the combined
//! noise of the *uncalibrated* model's comparison (its two bands, weighted by the number of
//! replicates as `compare` weighs them, `analysis::lab::weights`), held fixed so that the
//! objective does not move its own yardstick, and pooled over the grid: one `στ` and one `σv` per measurement (the root mean square of the
//! pointwise bands). A pointwise spread of three seeds is no yardstick: where they agree by
//! chance it is near zero, that point dominates the error, and the minimum moves with it.
//!
//! Uncertainty of the recovered value, one parameter (Brent): the spread of per-seed fits. Each
//! evaluation keeps the curve error of every seed's curve alone; each seed's minimum (the
//! parabola through its three lowest evaluations, kept inside the evaluated range) stands for
//! the fit a specimen would give. σ = their standard deviation × √(1/r + 1/n), `r` the measured
//! specimens (replicates; the fewest over the measurements), `n` the seeds: the measured mean and
//! the model mean each carry their packings' luck (one specimen: √(1 + 1/n)); the stated
//! uncertainty is the 95 % interval `± t(n−1)·σ` (Student, as in `compare`). No extra runs.
//! Several parameters (Nelder–Mead): linearised per-seed fits `δp_s = (JᵀJ)⁻¹Jᵀ r_s` around the
//! optimum (`J` by finite differences), same σ and interval.

use super::config::ShearConfig;
use super::diagnose::{run_batch, Log};
use super::lab;
use crate::analysis::lab::{Band, Comparison, Curve};
use crate::io::measurement::Measurement;
use crate::physics::effects::Effect;
use std::cell::RefCell;
use std::path::Path;

/// What to fit.
pub struct CalPlan<'a> {
    pub model: &'a ShearConfig,
    pub registry: &'a [&'static Effect],
    /// The parameters: the added effect first, then model parameters; each with its search
    /// interval (SI).
    pub params: Vec<(&'static Effect, (f64, f64))>,
    pub seeds: Vec<u64>,
    pub base: &'a Path,
    pub cache: Option<&'a Path>,
    /// Largest number of minimiser iterations.
    pub max_iters: u64,
    pub log: Log<'a>,
}

/// One objective evaluation.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Eval {
    pub values: Vec<f64>,
    pub error: f64,
    /// The curve error of each seed's curve alone (same yardstick).
    pub per_seed: Vec<f64>,
}

/// The result.
pub struct Calibration {
    pub names: Vec<&'static str>,
    pub values: Vec<f64>,
    /// σ of each value (linearised per-seed fits).
    pub sd: Vec<f64>,
    /// Half-width of the 95 % interval, `t(n−1)·σ`.
    pub ci95: Vec<f64>,
    pub history: Vec<Eval>,
    pub error_before: f64,
    pub error_after: f64,
    pub before: Vec<Comparison>,
    /// The calibrated model's band on the grid of `before`.
    pub after: Vec<Band>,
    /// The model with the fitted values switched on.
    pub config: ShearConfig,
}

struct Problem<'a> {
    plan: &'a CalPlan<'a>,
    targets: Vec<Target>,
    history: RefCell<Vec<Eval>>,
}

/// One measurement: its configuration, grid, measured mean curve and the fixed yardstick.
struct Target {
    cfg: ShearConfig,
    area_corrected: bool,
    measured: Band,
    grid: Vec<f64>,
    sd_tau: Vec<f64>,
    sd_dv: Vec<f64>,
    /// Measured replicates (specimens).
    replicates: usize,
}

impl Problem<'_> {
    /// Per target: the model curves per seed at `values`.
    fn curves(&self, values: &[f64]) -> Result<Vec<Vec<Curve>>, String> {
        let eff: Vec<(String, f64)> = self
            .plan
            .params
            .iter()
            .zip(values)
            .map(|((e, _), v)| (e.name.to_string(), *v))
            .collect();
        let jobs: Vec<_> = self
            .targets
            .iter()
            .flat_map(|t| {
                self.plan
                    .seeds
                    .iter()
                    .map(|&s| (t.cfg.clone(), eff.clone(), s))
                    .collect::<Vec<_>>()
            })
            .collect();
        let sims = run_batch(
            &jobs,
            self.plan.registry,
            self.plan.base,
            self.plan.cache,
            self.plan.log,
        )?;
        let n = self.plan.seeds.len();
        Ok(self
            .targets
            .iter()
            .enumerate()
            .map(|(k, t)| {
                (0..n)
                    .map(|s| {
                        crate::analysis::lab::resample(
                            &sims[k * n + s].curve(t.area_corrected),
                            &t.grid,
                        )
                    })
                    .collect()
            })
            .collect())
    }

    /// The whitened residual of the seed-mean curves (or of `one` seed's curve), stacked.
    fn residual(&self, curves: &[Vec<Curve>], one: Option<usize>) -> Vec<f64> {
        let mut r = Vec::new();
        for (t, cs) in self.targets.iter().zip(curves) {
            let pick: Vec<&Curve> = match one {
                Some(s) => vec![&cs[s]],
                None => cs.iter().collect(),
            };
            let m = pick.len() as f64;
            for k in 0..t.grid.len() {
                let tau = pick.iter().map(|c| c.tau[k]).sum::<f64>() / m;
                r.push((tau - t.measured.mean.tau[k]) / t.sd_tau[k]);
            }
            for k in 0..t.grid.len() {
                let dv = pick.iter().map(|c| c.dv[k]).sum::<f64>() / m;
                r.push((dv - t.measured.mean.dv[k]) / t.sd_dv[k]);
            }
        }
        r
    }

    fn error_of(r: &[f64]) -> f64 {
        (r.iter().map(|x| x * x).sum::<f64>() / r.len().max(1) as f64).sqrt()
    }

    fn clamp(&self, values: &[f64]) -> Vec<f64> {
        self.plan
            .params
            .iter()
            .zip(values)
            .map(|((e, (lo, hi)), v)| v.clamp(lo.max(e.range.0), hi.min(e.range.1)))
            .collect()
    }

    fn evaluate(&self, values: &[f64]) -> Result<f64, String> {
        let v = self.clamp(values);
        let c = self.curves(&v)?;
        let e = Self::error_of(&self.residual(&c, None));
        let per_seed = (0..self.plan.seeds.len())
            .map(|k| Self::error_of(&self.residual(&c, Some(k))))
            .collect();
        let mut h = self.history.borrow_mut();
        (self.plan.log)(&format!(
            "evaluation {}: {:?} → curve error {e:.4}",
            h.len() + 1,
            v
        ));
        h.push(Eval {
            values: v,
            error: e,
            per_seed,
        });
        Ok(e)
    }
}

impl Problem<'_> {
    /// Linearised per-seed fits around `best` (several parameters): the shift of each seed.
    fn linearised_shifts(&self, best: &[f64], at: &[Vec<Curve>]) -> Result<Vec<Vec<f64>>, String> {
        let n = self.plan.seeds.len();
        let best = best.to_vec();
        let r0 = self.residual(at, None);
        let mut jac = nalgebra::DMatrix::zeros(r0.len(), best.len());
        for (k, (e, _)) in self.plan.params.iter().enumerate() {
            let mut p = best.clone();
            let h = if e.log_scale {
                0.2 * best[k]
            } else {
                0.1 * best[k].abs().max(0.05 * (e.range.1 - e.range.0).min(1.0))
            };
            p[k] = if best[k] + h <= e.range.1 {
                best[k] + h
            } else {
                best[k] - h
            };
            let step = p[k] - best[k];
            let c = self.curves(&p)?;
            let r = self.residual(&c, None);
            for i in 0..r0.len() {
                jac[(i, k)] = (r[i] - r0[i]) / step;
            }
        }
        let jtj = jac.transpose() * &jac;
        let inv = jtj
            .clone()
            .try_inverse()
            .unwrap_or_else(|| nalgebra::DMatrix::zeros(best.len(), best.len()));
        let mut shifts: Vec<Vec<f64>> = vec![Vec::new(); best.len()];
        for s in 0..n {
            let rs = nalgebra::DVector::from_vec(self.residual(at, Some(s)))
                - nalgebra::DVector::from_column_slice(&r0);
            let dp = &inv * (jac.transpose() * rs);
            for k in 0..best.len() {
                shifts[k].push(dp[k]);
            }
        }
        Ok(shifts)
    }
}

/// Per-seed fits of one parameter from the history: each seed's minimum, the vertex of the
/// parabola through its three lowest evaluations (distinct values), kept within the evaluated
/// range; the evaluated minimum when the parabola opens downwards. Returns one list (one
/// parameter) of the seeds' minima. With `log`, the parabolas are fitted in the logarithm of
/// the value (the scale Brent searched), and the minima are returned as values.
fn per_seed_fits(history: &[Eval], n: usize, log: bool) -> Vec<Vec<f64>> {
    let fwd = |x: f64| if log { x.ln() } else { x };
    let back = |x: f64| if log { x.exp() } else { x };
    let mut out = Vec::with_capacity(n);
    let lo = history
        .iter()
        .map(|e| fwd(e.values[0]))
        .fold(f64::INFINITY, f64::min);
    let hi = history
        .iter()
        .map(|e| fwd(e.values[0]))
        .fold(f64::NEG_INFINITY, f64::max);
    for s in 0..n {
        let mut pts: Vec<(f64, f64)> = history
            .iter()
            .filter_map(|e| e.per_seed.get(s).map(|v| (fwd(e.values[0]), *v)))
            .collect();
        pts.sort_by(|a, b| a.1.total_cmp(&b.1));
        pts.dedup_by(|a, b| (a.0 - b.0).abs() <= 1e-12 * a.0.abs().max(1e-300));
        let Some(&(x0, _)) = pts.first() else {
            continue;
        };
        let v = if pts.len() >= 3 {
            let ((a, fa), (b, fb), (c, fc)) = (pts[0], pts[1], pts[2]);
            let num = (b - a).powi(2) * (fb - fc) - (b - c).powi(2) * (fb - fa);
            let den = (b - a) * (fb - fc) - (b - c) * (fb - fa);
            // Curvature sign: the parabola's leading coefficient.
            let k = ((fc - fa) / (c - a) - (fb - fa) / (b - a)) / (c - b);
            if den.abs() > 0.0 && k > 0.0 {
                (b - 0.5 * num / den).clamp(lo, hi)
            } else {
                x0
            }
        } else {
            x0
        };
        out.push(back(v));
    }
    vec![out]
}

/// The several-parameter problem for Nelder–Mead.
struct Multi<'a>(&'a Problem<'a>);

impl argmin::core::CostFunction for Multi<'_> {
    type Param = Vec<f64>;
    type Output = f64;
    fn cost(&self, p: &Vec<f64>) -> Result<f64, argmin::core::Error> {
        self.0.evaluate(p).map_err(argmin::core::Error::msg)
    }
}

/// The one-parameter problem for Brent; with `.1` its argument is the logarithm of the value.
struct Scalar<'a>(&'a Problem<'a>, bool);

impl argmin::core::CostFunction for Scalar<'_> {
    type Param = f64;
    type Output = f64;
    fn cost(&self, p: &f64) -> Result<f64, argmin::core::Error> {
        let v = if self.1 { p.exp() } else { *p };
        self.0.evaluate(&[v]).map_err(argmin::core::Error::msg)
    }
}

/// Whether a one-parameter plan is searched in the logarithm of its value: the effect is on a
/// log scale and its bracket is positive.
fn log_search(plan: &CalPlan) -> bool {
    plan.params.len() == 1 && plan.params[0].0.log_scale && plan.params[0].1 .0 > 0.0
}

/// Fits the plan's parameters to the measurements.
pub fn calibrate(ms: &[Measurement], plan: &CalPlan) -> Result<Calibration, String> {
    use argmin::core::{Executor, State};
    let n = plan.seeds.len();
    if n < 2 {
        return Err("--seeds: calibration needs at least two packing seeds (its uncertainty is their spread)".into());
    }
    // The uncalibrated model: the yardstick and the "before".
    let mut targets = Vec::new();
    let mut before = Vec::new();
    for m in ms {
        let (curves, cond) = lab::measured_curves(m)?;
        let cfg = lab::config_for(cond, plan.model);
        let jobs: Vec<_> = plan
            .seeds
            .iter()
            .map(|&s| (cfg.clone(), vec![], s))
            .collect();
        let sims = run_batch(&jobs, plan.registry, plan.base, plan.cache, plan.log)?;
        let sc: Vec<Curve> = sims.iter().map(|s| s.curve(m.area_corrected)).collect();
        let cmp = crate::analysis::lab::compare(
            &curves,
            (m.noise.shear_stress, m.noise.vertical_displacement),
            &sc,
        );
        // Pooled over the grid: one σ per curve and measurement (see the module note).
        let comb = |a: &[f64], b: &[f64]| -> Vec<f64> {
            let v =
                a.iter().zip(b).map(|(x, y)| x * x + y * y).sum::<f64>() / a.len().max(1) as f64;
            vec![v.sqrt().max(1e-300); a.len()]
        };
        targets.push(Target {
            cfg,
            area_corrected: m.area_corrected,
            sd_tau: comb(&cmp.measured.sd_tau, &cmp.simulated.sd_tau),
            sd_dv: comb(&cmp.measured.sd_dv, &cmp.simulated.sd_dv),
            measured: cmp.measured.clone(),
            grid: cmp.grid.clone(),
            replicates: curves.len(),
        });
        before.push(cmp);
    }
    let problem = Problem {
        plan,
        targets,
        history: RefCell::new(Vec::new()),
    };
    let error_before = {
        let c = problem.curves(&[])?;
        Problem::error_of(&problem.residual(&c, None))
    };
    let log = log_search(plan);
    let best: Vec<f64> = if plan.params.len() == 1 {
        let (lo, hi) = plan.params[0].1;
        // A parameter that spans decades (log scale: a strength, a modulus, a factor) is searched
        // in its logarithm, so that a bracket of (1 kPa, 1 GPa) is not all spent on its top.
        let (lo, hi) = if log { (lo.ln(), hi.ln()) } else { (lo, hi) };
        // Tolerance: 3 % of the bracket (below the packing uncertainty of the result, which is
        // the spread of per-seed fits); the iterations are bounded by `max_iters` (≤ 8 keeps a
        // micro-scale calibration within the CI budget).
        let solver =
            argmin::solver::brent::BrentOpt::new(lo, hi).set_tolerance(1e-8, 0.03 * (hi - lo));
        let res = Executor::new(Scalar(&problem, log), solver)
            .configure(|s| s.max_iters(plan.max_iters))
            .run()
            .map_err(|e| format!("calibration: {e}"))?;
        let u = *res
            .state()
            .get_best_param()
            .ok_or("calibration: no evaluation succeeded")?;
        vec![if log { u.exp() } else { u }]
    } else {
        // Nelder–Mead from the interval centres, the simplex spanning a quarter of each interval.
        let centre: Vec<f64> = plan
            .params
            .iter()
            .map(|(_, (a, b))| 0.5 * (a + b))
            .collect();
        let mut simplex = vec![centre.clone()];
        for (k, (_, (a, b))) in plan.params.iter().enumerate() {
            let mut p = centre.clone();
            p[k] += 0.25 * (b - a);
            simplex.push(p);
        }
        let solver = argmin::solver::neldermead::NelderMead::new(simplex)
            .with_sd_tolerance(1e-3)
            .map_err(|e| e.to_string())?;
        let res = Executor::new(Multi(&problem), solver)
            .configure(|s| s.max_iters(plan.max_iters))
            .run()
            .map_err(|e| format!("calibration: {e}"))?;
        problem.clamp(
            res.state()
                .get_best_param()
                .ok_or("calibration: no evaluation succeeded")?,
        )
    };
    // The best evaluated point (the minimiser's best, or an earlier better one).
    let best = problem
        .history
        .borrow()
        .iter()
        .min_by(|a, b| a.error.total_cmp(&b.error))
        .map(|e| e.values.clone())
        .unwrap_or(best);
    let at = problem.curves(&best)?;
    let error_after = Problem::error_of(&problem.residual(&at, None));
    let shifts = if best.len() == 1 {
        per_seed_fits(&problem.history.borrow(), n, log)
    } else {
        problem.linearised_shifts(&best, &at)?
    };
    // Each seed's fit carries its packing's luck; the measured specimens carry theirs, so the
    // spread of one fit enters as √(1/r + 1/n) (r the fewest replicates of the measurements: one
    // specimen is one more draw, √(1 + 1/n)).
    let r = problem
        .targets
        .iter()
        .map(|t| t.replicates)
        .min()
        .unwrap_or(1);
    let luck = crate::analysis::lab::packing_luck(r, n).sqrt();
    let sd: Vec<f64> = shifts
        .iter()
        .map(|v| crate::analysis::lab::mean_std(v).1 * luck)
        .collect();
    let t = crate::analysis::lab::z_threshold(n);
    let ci95 = sd.iter().map(|s| s * t).collect();
    let mut config = plan.model.clone();
    for ((e, _), v) in plan.params.iter().zip(&best) {
        config.set_effect(plan.registry, e.name, *v)?;
    }
    // The calibrated band on the grid of the "before" comparison (weighted as there).
    let after = problem
        .targets
        .iter()
        .zip(&at)
        .map(|(t, cs)| {
            let w = crate::analysis::lab::weights(t.replicates, n).model;
            let mut b = crate::analysis::lab::band(cs, &t.grid);
            b.sd_tau.iter_mut().for_each(|s| *s *= w);
            b.sd_dv.iter_mut().for_each(|s| *s *= w);
            b
        })
        .collect();
    let history = problem.history.borrow().clone();
    Ok(Calibration {
        names: plan.params.iter().map(|(e, _)| e.name).collect(),
        values: best,
        sd,
        ci95,
        history,
        error_before,
        error_after,
        before,
        after,
        config,
    })
}

/// The calibrated run file: the model's text with the fitted lines set in `[effects]` /
/// `[parameters]` (other lines, comments included, kept).
pub fn calibrated_toml(model_text: &str, cal: &Calibration) -> Result<String, String> {
    use crate::physics::effects::parameters::PARAMETERS;
    let mut doc: toml::Table = model_text.parse().map_err(|e| format!("{e}"))?;
    for (name, v) in cal.names.iter().zip(&cal.values) {
        let table = if PARAMETERS.iter().any(|p| p.name == *name) {
            "parameters"
        } else {
            "effects"
        };
        let t = doc
            .entry(table)
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        if let toml::Value::Table(t) = t {
            t.insert(name.to_string(), toml::Value::Float(*v));
        }
    }
    let mut text = String::from("# calibrated by sandrubber calibrate\n");
    text.push_str(&toml::to_string(&doc).map_err(|e| e.to_string())?);
    Ok(text)
}

/// Writes `calibrate_history.csv`, `calibrate_history.png`, `calibrate_overlay.png` (per
/// measurement `calibrate_overlay_<k>.png` when several) and `calibrated.toml` into `dir`
/// (atomically); returns the summary text.
pub fn write_outputs(
    dir: &Path,
    model_text: &str,
    model_name: &str,
    cal: &Calibration,
) -> Result<String, String> {
    use std::fmt::Write;
    let io = |e: crate::io::atomic::IoError| e.to_string();
    let mut csv = format!("evaluation,{},curve_error\n", cal.names.join(","));
    for (k, e) in cal.history.iter().enumerate() {
        let vals: Vec<String> = e.values.iter().map(|v| format!("{v:e}")).collect();
        let _ = writeln!(csv, "{},{},{:e}", k + 1, vals.join(","), e.error);
    }
    crate::io::atomic::write_atomic(&dir.join("calibrate_history.csv"), csv.as_bytes())
        .map_err(io)?;
    let series = vec![crate::io::plot::Series {
        label: "curve error (mean squared whitened misfit)".into(),
        x: (1..=cal.history.len()).map(|k| k as f64).collect(),
        y: cal.history.iter().map(|e| e.error).collect(),
    }];
    crate::io::plot::write_line_plot(
        &dir.join("calibrate_history.png"),
        &crate::io::plot::LinePlot {
            title: &format!("calibration of {} on '{model_name}'", cal.names.join(", ")),
            x_label: "evaluation",
            y_label: "curve error (1)",
            series: &series,
        },
    )
    .map_err(|e| e.to_string())?;
    for (k, (b, a)) in cal.before.iter().zip(&cal.after).enumerate() {
        let name = if cal.before.len() == 1 {
            "calibrate_overlay.png".to_string()
        } else {
            format!("calibrate_overlay_{}.png", k + 1)
        };
        let label: Vec<String> = cal
            .names
            .iter()
            .zip(&cal.values)
            .map(|(n, v)| format!("{n} = {v:.4e}"))
            .collect();
        crate::io::plot_compare::write_bands(
            &dir.join(name),
            &format!("before / after calibration ({})", label.join(", ")),
            &b.grid,
            &[
                ("measured", &b.measured),
                ("model before", &b.simulated),
                ("model calibrated", a),
            ],
            &[],
        )
        .map_err(|e| e.to_string())?;
    }
    let toml_text = calibrated_toml(model_text, cal)?;
    crate::io::atomic::write_atomic(&dir.join("calibrated.toml"), toml_text.as_bytes())
        .map_err(io)?;
    let mut t = String::new();
    for (k, name) in cal.names.iter().enumerate() {
        let _ = writeln!(
            t,
            "{name} = {:.5e} ± {:.2e} (1σ; 95 %: ± {:.2e}; σ from {})",
            cal.values[k],
            cal.sd[k],
            cal.ci95[k],
            if cal.names.len() == 1 {
                "the spread of per-seed fits"
            } else {
                "linearised per-seed fits"
            }
        );
    }
    let _ = writeln!(
        t,
        "curve error {:.4} → {:.4} ({:.1} % lower) in {} evaluations; wrote calibrated.toml, calibrate_history.csv/png, calibrate_overlay.png",
        cal.error_before,
        cal.error_after,
        100.0 * (1.0 - cal.error_after / cal.error_before),
        cal.history.len()
    );
    crate::io::atomic::write_atomic(&dir.join("calibrate.txt"), t.as_bytes()).map_err(io)?;
    Ok(t)
}

#[cfg(test)]
mod tests {
    use super::{per_seed_fits, Eval};

    /// Per-seed curve errors that are exact parabolas — in the value, or in its logarithm —
    /// give each seed's vertex to float rounding (1e-9 relative), whatever order the
    /// evaluations came in.
    #[test]
    fn per_seed_fits_find_each_seed_vertex_on_its_scale() {
        let minima = [0.12, 0.15, 0.17];
        let at = |x: f64, log: bool| -> Eval {
            let u = if log { x.ln() } else { x };
            Eval {
                values: vec![x],
                error: 0.0,
                per_seed: minima
                    .iter()
                    .map(|&m| {
                        let um = if log { f64::ln(m) } else { m };
                        1.0 + 3.0 * (u - um).powi(2)
                    })
                    .collect(),
            }
        };
        for log in [false, true] {
            let h: Vec<Eval> = [0.2, 0.1, 0.16, 0.13, 0.3]
                .iter()
                .map(|&x| at(x, log))
                .collect();
            let fits = per_seed_fits(&h, 3, log);
            for (f, m) in fits[0].iter().zip(minima) {
                assert!((f - m).abs() <= 1e-9 * m, "log {log}: {f} vs {m}");
            }
        }
    }
}

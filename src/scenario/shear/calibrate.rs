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
//! Uncertainty of the recovered value: two independent parts, their 95 % half-widths added in
//! quadrature. No extra runs.
//! - **Packings.** One parameter (Brent): the spread of per-seed fits. Each evaluation keeps the
//!   curve error of every seed's curve alone; each seed's minimum (the vertex of the
//!   least-squares parabola of its squared error over all the evaluations, kept
//!   inside the evaluated range) stands for the fit a specimen would give. σ = their standard
//!   deviation × √(1/r + 1/n), `r` the measured specimens (replicates; the fewest over the
//!   measurements), `n` the seeds: the measured mean and the model mean each carry their
//!   packings' luck (one specimen: √(1 + 1/n)); the 95 % half-width is `t(n−1)·σ` (Student, as
//!   in `compare`). Several parameters (Nelder–Mead): linearised per-seed fits
//!   `δp_s = (JᵀJ)⁻¹Jᵀ r_s` around the optimum (`J` by finite differences), same σ.
//! - **Search.** The curve error is rough (a packing's response to a small change of a
//!   parameter is chaotic), so its lowest evaluation is partly luck: how far the smooth minimum
//!   may lie from it ([`Search`]). Several parameters: the Gauss–Newton step to the linearised
//!   minimum.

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
    /// Half-width of the 95 % interval: the packing part `t(n−1)·σ` and the search part in
    /// quadrature.
    pub ci95: Vec<f64>,
    /// The packing part of `ci95`, `t(n−1)·σ`.
    pub packing95: Vec<f64>,
    /// The search part of `ci95` (see [`Search`]; several parameters: the Gauss–Newton step
    /// from the best point to the linearised minimum).
    pub search: Vec<Search>,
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
    /// Linearised per-seed fits around `best` (several parameters): the shift of each seed, and
    /// the Gauss–Newton step from `best` to the minimum of the linearised mean curve error (how
    /// far the minimiser stopped from it: the search part of the uncertainty).
    fn linearised_shifts(
        &self,
        best: &[f64],
        at: &[Vec<Curve>],
    ) -> Result<(Vec<Vec<f64>>, Vec<f64>), String> {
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
        let step = -(&inv * (jac.transpose() * nalgebra::DVector::from_column_slice(&r0)));
        Ok((shifts, step.iter().copied().collect()))
    }
}

/// A least-squares parabola `y ≈ a + b·u + c·u²` through points `(u, y)`.
#[derive(Debug, Clone, Copy)]
struct Parabola {
    /// Where it is lowest (only meaningful when `curvature > 0`).
    vertex: f64,
    curvature: f64,
    /// Fieller's 95 % interval of the vertex from the scatter about the parabola: the `u` where
    /// the slope `b + 2cu` is within `t(dof)` standard errors of zero. `None` when that set is
    /// unbounded — the curvature is not above `t(dof)` of its own standard error — or with three
    /// points (no degrees of freedom left).
    interval: Option<(f64, f64)>,
}

/// The least-squares parabola through `pts` (at least three distinct `u`), or `None`.
/// Centred and scaled to the points' spread, so the normal equations stay well conditioned.
fn parabola(pts: &[(f64, f64)]) -> Option<Parabola> {
    let m = pts.len();
    if m < 3 {
        return None;
    }
    let mean = pts.iter().map(|p| p.0).sum::<f64>() / m as f64;
    let scale = pts.iter().map(|p| (p.0 - mean).abs()).fold(0.0, f64::max);
    if scale <= 0.0 {
        return None;
    }
    let x = nalgebra::DMatrix::from_fn(m, 3, |i, k| ((pts[i].0 - mean) / scale).powi(k as i32));
    let y = nalgebra::DVector::from_iterator(m, pts.iter().map(|p| p.1));
    let inv = (x.transpose() * &x).try_inverse()?;
    let beta = &inv * (x.transpose() * &y);
    let (b, c) = (beta[1], beta[2]);
    let dof = m - 3;
    // Fieller: (b + 2cw)² ≤ t²·var(b + 2cw) in the scaled coordinate w, a quadratic
    // A w² + B w + C ≤ 0 with a bounded solution exactly when A > 0.
    let interval = (dof > 0)
        .then(|| {
            // A scatter below the rounding of the errors is no measurement of roughness (an
            // exact parabola): floored at 1e-12 of the largest.
            let floor = 1e-12 * y.amax();
            let s2 = ((&y - &x * &beta).norm_squared() / dof as f64).max(floor * floor);
            let t2 = crate::analysis::lab::z_threshold(dof + 1).powi(2);
            let (vbb, vbc, vcc) = (s2 * inv[(1, 1)], s2 * inv[(1, 2)], s2 * inv[(2, 2)]);
            let a = 4.0 * (c * c - t2 * vcc);
            let bq = 4.0 * (b * c - t2 * vbc);
            let cq = b * b - t2 * vbb;
            let disc = bq * bq - 4.0 * a * cq;
            (a > 0.0 && c > 0.0 && disc >= 0.0).then(|| {
                let r = disc.sqrt();
                let (w1, w2) = ((-bq - r) / (2.0 * a), (-bq + r) / (2.0 * a));
                (mean + scale * w1, mean + scale * w2)
            })
        })
        .flatten();
    Some(Parabola {
        vertex: mean - 0.5 * b / c * scale,
        curvature: c / (scale * scale),
        interval,
    })
}

/// The evaluations of a one-parameter history at distinct values, in the search coordinate
/// (`fwd`): `(u, index)`, the best (the lowest curve error) first, then by distance from it (a
/// fixed order, so the parabolas' sums are added in one order). All of them enter the parabolas: Brent's first evaluations span the bracket and anchor the
/// curvature, its last ones cluster near the lowest (measured at micro: without the farthest of
/// seven the rolling-resistance parabola was no longer significantly curved).
fn distinct_evaluations(history: &[Eval], fwd: impl Fn(f64) -> f64) -> Vec<(f64, usize)> {
    let Some(best) =
        (0..history.len()).min_by(|&a, &b| history[a].error.total_cmp(&history[b].error))
    else {
        return Vec::new();
    };
    let ub = fwd(history[best].values[0]);
    let mut pts: Vec<(f64, usize)> = (0..history.len())
        .map(|k| (fwd(history[k].values[0]), k))
        .collect();
    // The best first (distance 0, ties to the best itself), then by distance; one per value.
    pts.sort_by(|a, b| {
        (a.0 - ub)
            .abs()
            .total_cmp(&(b.0 - ub).abs())
            .then_with(|| (a.1 != best).cmp(&(b.1 != best)))
    });
    let mut out: Vec<(f64, usize)> = Vec::new();
    for p in pts {
        if out
            .iter()
            .all(|q| (q.0 - p.0).abs() > 1e-12 * q.0.abs().max(1e-300))
        {
            out.push(p);
        }
    }
    out
}

/// The range of the evaluated values in the search coordinate.
fn evaluated_range(history: &[Eval], fwd: impl Fn(f64) -> f64) -> (f64, f64) {
    history
        .iter()
        .map(|e| fwd(e.values[0]))
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), u| {
            (lo.min(u), hi.max(u))
        })
}

/// Per-seed fits of one parameter from the history: each seed's minimum, the vertex of the
/// least-squares parabola of its squared curve error over the evaluations ([`distinct_evaluations`]; the
/// squared error is a parabola where the curves respond linearly to the parameter), kept within
/// the evaluated range; the seed's lowest evaluation when the parabola does not
/// open upwards. Returns one list (one parameter) of the seeds' minima. With `log`, the
/// parabolas are fitted in the logarithm of the value (the scale Brent searched), and the
/// minima are returned as values.
fn per_seed_fits(history: &[Eval], n: usize, log: bool) -> Vec<Vec<f64>> {
    let fwd = |x: f64| if log { x.ln() } else { x };
    let back = |x: f64| if log { x.exp() } else { x };
    let (lo, hi) = evaluated_range(history, fwd);
    let evals = distinct_evaluations(history, fwd);
    let mut out = Vec::with_capacity(n);
    for s in 0..n {
        let pts: Vec<(f64, f64)> = evals
            .iter()
            .filter_map(|&(u, k)| history[k].per_seed.get(s).map(|e| (u, e * e)))
            .collect();
        let Some(lowest) = pts.iter().min_by(|a, b| a.1.total_cmp(&b.1)).map(|p| p.0) else {
            continue;
        };
        let v = match parabola(&pts) {
            Some(q) if q.curvature > 0.0 => q.vertex.clamp(lo, hi),
            _ => lowest,
        };
        out.push(back(v));
    }
    vec![out]
}

/// How far the smooth minimum of the curve error may lie from the best evaluated value, one
/// parameter: the second part of the recovered value's uncertainty, besides the packings'.
///
/// A packing's response to a small change of a parameter is chaotic, so the curve error is rough
/// (at mini scale 296.9, 300.5 and 304.9 kPa of cohesion gave 1.18, 0.54, 0.89), and the lowest
/// evaluation is partly luck. The least-squares parabola of the squared error over all the
/// evaluations ([`distinct_evaluations`]) locates the smooth minimum with a standard error from its scatter about the
/// parabola: Fieller's 95 % interval of its vertex (with `t(dof)`), within the bracket. When
/// the parabola does not locate a minimum — Fieller's set is unbounded when the curvature is not
/// above `t(dof)` of its own standard error (the roughness hides the trend), or three
/// evaluations only — the minimum may be anywhere in the bracket, and the interval is the
/// bracket. The half-width is the larger side of the interval in value
/// units (with `log` the search coordinate is the logarithm, so the sides differ).
#[derive(Debug, Clone, Copy)]
pub struct Search {
    /// The 95 % half-width.
    pub half_width: f64,
    /// The smooth minimum, when the parabola located one.
    pub vertex: Option<f64>,
    /// Evaluations the parabola was fitted to.
    pub evaluations: usize,
}

/// Fractions of the bracket (in the search coordinate) evaluated after Brent when its
/// evaluations do not locate the minimum: near its two ends and at its centre. Brent's own
/// points crowd around its lowest evaluation, where a parabola's curvature is least determined;
/// points far apart fix it. On the simulated rough objective of the tests (roughness sd 1, a
/// third of the parabola's rise over a third of the bracket) they raise the share of objectives
/// whose minimum is located from a few per cent to 100 %, and cut the median half-width from the
/// bracket's 0.62 to 0.15, the coverage at 93 %. (At 1/6, 1/2, 5/6 and kept a tenth of the
/// bracket from every evaluation: 91 % located, 0.20.)
const DESIGN: [f64; 3] = [0.1, 0.5, 0.9];

/// The design points to evaluate (values), one parameter: none when the evaluations already
/// locate the minimum ([`search_term`] finds a parabola), else those of [`DESIGN`] farther than
/// Brent's tolerance (3 % of the bracket) from every evaluation. At most three more
/// evaluations, once.
fn design_points(history: &[Eval], log: bool, bracket: (f64, f64)) -> Vec<f64> {
    if search_term(history, log, bracket).vertex.is_some() {
        return Vec::new();
    }
    let fwd = |x: f64| if log { x.ln() } else { x };
    let back = |u: f64| if log { u.exp() } else { u };
    let (lo, hi) = (fwd(bracket.0), fwd(bracket.1));
    DESIGN
        .iter()
        .map(|f| lo + f * (hi - lo))
        .filter(|u| {
            history
                .iter()
                .all(|e| (fwd(e.values[0]) - u).abs() > 0.03 * (hi - lo))
        })
        .map(back)
        .collect()
}

fn search_term(history: &[Eval], log: bool, bracket: (f64, f64)) -> Search {
    let fwd = |x: f64| if log { x.ln() } else { x };
    let back = |u: f64| if log { u.exp() } else { u };
    let evals = distinct_evaluations(history, fwd);
    let Some(&(_, best)) = evals.first() else {
        return Search {
            half_width: 0.0,
            vertex: None,
            evaluations: 0,
        };
    };
    let (blo, bhi) = (fwd(bracket.0), fwd(bracket.1));
    let pts: Vec<(f64, f64)> = evals
        .iter()
        .map(|&(u, k)| (u, history[k].error * history[k].error))
        .collect();
    // The interval of the smooth minimum in the search coordinate, within the bracket.
    let (from, to, vertex) = match parabola(&pts) {
        Some(Parabola {
            vertex,
            interval: Some((a, b)),
            ..
        }) => (a.max(blo), b.min(bhi), Some(vertex.clamp(blo, bhi))),
        _ => (blo, bhi, None),
    };
    let bv = history[best].values[0];
    Search {
        half_width: (bv - back(from)).max(back(to) - bv).max(0.0),
        vertex: vertex.map(back),
        evaluations: evals.len(),
    }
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
    // Where Brent's evaluations do not locate the minimum, the design points spread over the
    // bracket give the parabola its leverage (see `design_points`).
    if plan.params.len() == 1 {
        let extra = design_points(&problem.history.borrow(), log, plan.params[0].1);
        for v in extra {
            problem.evaluate(&[v])?;
        }
    }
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
    let (shifts, search) = if best.len() == 1 {
        let h = problem.history.borrow();
        (
            per_seed_fits(&h, n, log),
            vec![search_term(&h, log, plan.params[0].1)],
        )
    } else {
        let (shifts, step) = problem.linearised_shifts(&best, &at)?;
        let search = step
            .iter()
            .map(|d| Search {
                half_width: d.abs(),
                vertex: None,
                evaluations: 0,
            })
            .collect();
        (shifts, search)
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
    let packing95: Vec<f64> = sd.iter().map(|s| s * t).collect();
    // The two parts are independent (the packings' luck, the roughness of the objective and
    // where the search stopped): their 95 % half-widths add in quadrature.
    let ci95 = packing95
        .iter()
        .zip(&search)
        .map(|(p, s)| p.hypot(s.half_width))
        .collect();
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
        packing95,
        search,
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
    // Each seed's own curve error too: the roughness of the objective, and what the per-seed
    // fits were made from, are then in the file.
    let seeds = cal.history.first().map_or(0, |e| e.per_seed.len());
    let seed_cols: String = (1..=seeds)
        .map(|s| format!(",curve_error_seed{s}"))
        .collect();
    let mut csv = format!(
        "evaluation,{},curve_error{seed_cols}\n",
        cal.names.join(",")
    );
    for (k, e) in cal.history.iter().enumerate() {
        let vals: Vec<String> = e.values.iter().map(|v| format!("{v:e}")).collect();
        let per: String = e.per_seed.iter().map(|v| format!(",{v:e}")).collect();
        let _ = writeln!(csv, "{},{},{:e}{per}", k + 1, vals.join(","), e.error);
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
        let s = &cal.search[k];
        let search = match (cal.names.len(), s.vertex) {
            (1, Some(v)) => format!(
                "Fieller's interval of the minimum of the parabola through the curve error of the {} evaluations, at {v:.4e}",
                s.evaluations
            ),
            (1, None) => format!(
                "the bracket: the {} evaluations' roughness hides the parabola's curvature, so they do not locate the minimum; more seeds (a smoother mean) or more evaluations would",
                s.evaluations
            ),
            _ => "the Gauss–Newton step to the linearised minimum".to_string(),
        };
        let _ = writeln!(
            t,
            "{name} = {:.5e} ± {:.2e} (95 %): packing ± {:.2e} (1σ {:.2e}, from {}) ⊕ search ± {:.2e} (from {search})",
            cal.values[k],
            cal.ci95[k],
            cal.packing95[k],
            cal.sd[k],
            if cal.names.len() == 1 {
                "the spread of per-seed fits"
            } else {
                "linearised per-seed fits"
            },
            s.half_width,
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
    use super::{per_seed_fits, search_term, Eval};

    /// Per-seed squared curve errors that are exact parabolas — in the value, or in its
    /// logarithm — give each seed's vertex to float rounding (1e-9 relative), whatever order
    /// the evaluations came in.
    #[test]
    fn per_seed_fits_find_each_seed_vertex_on_its_scale() {
        let minima = [0.12, 0.15, 0.17];
        let at = |x: f64, log: bool| -> Eval {
            let u = if log { x.ln() } else { x };
            let per_seed: Vec<f64> = minima
                .iter()
                .map(|&m| {
                    let um = if log { f64::ln(m) } else { m };
                    (1.0 + 3.0 * (u - um).powi(2)).sqrt()
                })
                .collect();
            Eval {
                values: vec![x],
                error: (per_seed.iter().map(|e| e * e).sum::<f64>() / 3.0).sqrt(),
                per_seed,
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

    /// A rough objective: the squared curve error a parabola `0.3 + 36 (u − u0)²` on the
    /// bracket (0, 1) plus independent noise of sd `rough` at every evaluation (the chaotic
    /// part), searched by Brent as `calibrate` does (3 % tolerance, 6 iterations). Over 300
    /// objectives with random `u0`, the search half-width must cover the smooth minimum in about
    /// 95 % of them: at least 90 % (a binomial 95 % of 300 trials spans ±2.5 %, and the delta
    /// method with 3 degrees of freedom is approximate) and at most 99.7 % where the parabola is
    /// located (an interval that always covers says nothing). The lowest evaluation's tolerance
    /// alone, or its distance to the parabola's vertex alone, covers far less often (checked, so
    /// the test fails if the search term is dropped). Without roughness the half-width shrinks
    /// to the optimiser's resolution. Measured (with the design points): coverage 1.000, 0.990,
    /// 0.960, 0.933, 0.923 at roughness 0, 0.1, 0.3, 1, 3 (a third and all of the parabola's
    /// rise over a third of the bracket for the last two); minimum located in 100 % of the
    /// objectives at 0.1 to 1, 63 % at 3; elsewhere the interval is the bracket. The evaluated range instead of
    /// the bracket missed the minimum a quarter of the time at roughness 3.
    #[test]
    fn search_interval_covers_the_smooth_minimum_of_a_rough_objective() {
        use argmin::core::{CostFunction, Executor};
        use rand::{Rng, SeedableRng};
        struct Rough {
            u0: f64,
            rough: f64,
            rng: std::cell::RefCell<rand_pcg::Pcg64>,
            history: std::cell::RefCell<Vec<Eval>>,
        }
        impl CostFunction for Rough {
            type Param = f64;
            type Output = f64;
            fn cost(&self, u: &f64) -> Result<f64, argmin::core::Error> {
                let mut rng = self.rng.borrow_mut();
                // Box–Muller: a standard normal from two uniforms.
                let (a, b): (f64, f64) = (rng.gen_range(1e-12..1.0), rng.gen());
                let xi = (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos();
                let e2 = 0.3 + 36.0 * (u - self.u0).powi(2) + self.rough * xi;
                let e = e2.max(1e-6).sqrt();
                self.history.borrow_mut().push(Eval {
                    values: vec![*u],
                    error: e,
                    per_seed: vec![e],
                });
                Ok(e)
            }
        }
        let mut draw = rand_pcg::Pcg64::seed_from_u64(7);
        for rough in [0.0, 0.1, 0.3, 1.0, 3.0] {
            let (mut covered, mut best_only, mut vertex_only, mut widths) = (0, 0, 0, Vec::new());
            let mut located = 0;
            let trials = 300;
            for trial in 0..trials {
                let u0 = draw.gen_range(0.15..0.85);
                let problem = Rough {
                    u0,
                    rough,
                    rng: std::cell::RefCell::new(rand_pcg::Pcg64::seed_from_u64(trial)),
                    history: Default::default(),
                };
                let solver =
                    argmin::solver::brent::BrentOpt::new(0.0, 1.0).set_tolerance(1e-8, 0.03);
                let problem = Executor::new(problem, solver)
                    .configure(|s| s.max_iters(6))
                    .run()
                    .unwrap()
                    .problem
                    .problem
                    .unwrap();
                // The design points, evaluated as `calibrate` evaluates them.
                let extra = super::design_points(&problem.history.borrow(), false, (0.0, 1.0));
                for u in extra {
                    problem.cost(&u).unwrap();
                }
                located += usize::from(
                    search_term(&problem.history.borrow(), false, (0.0, 1.0))
                        .vertex
                        .is_some(),
                );
                let h = problem.history.into_inner();
                let s = search_term(&h, false, (0.0, 1.0));
                let best = h
                    .iter()
                    .min_by(|a, b| a.error.total_cmp(&b.error))
                    .unwrap()
                    .values[0];
                let off = (best - u0).abs();
                // 1e-12: float rounding of the interval's ends (an exact parabola puts the
                // smooth minimum on them).
                covered += usize::from(off <= s.half_width + 1e-12);
                best_only += usize::from(off <= 0.03);
                let v = s.vertex.unwrap_or(best);
                vertex_only += usize::from(off <= (best - v).abs());
                widths.push(s.half_width);
            }
            widths.sort_by(f64::total_cmp);
            let cover = covered as f64 / trials as f64;
            let median = widths[trials as usize / 2];
            eprintln!(
                "roughness {rough}: coverage {cover:.3}, median half-width {median:.4}, \
                 located {:.3}, tolerance alone {:.3}, vertex offset alone {:.3}",
                located as f64 / trials as f64,
                best_only as f64 / trials as f64,
                vertex_only as f64 / trials as f64
            );
            if rough == 0.0 {
                // Exact parabola: the vertex is the minimum, and the half-width is the offset
                // of the best evaluation from it (Brent's resolution, ≤ its 3 % tolerance
                // plus rounding).
                assert!(cover >= 0.99, "coverage {cover}");
                assert!(median <= 0.03, "median half-width {median}");
            } else {
                assert!(
                    (0.90..=0.997).contains(&cover),
                    "roughness {rough}: coverage {cover}"
                );
                assert!(
                    (best_only as f64) < 0.8 * covered as f64
                        && (vertex_only as f64) < 0.8 * covered as f64,
                    "roughness {rough}: the search term adds nothing ({best_only}, {vertex_only} of {covered})"
                );
            }
        }
    }
}

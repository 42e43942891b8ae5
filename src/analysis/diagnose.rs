//! What is missing from a model: the residual between a measurement and the model split into
//! the part that re-tuning the model's own parameters absorbs and the model-form rest, and the
//! candidate effects ranked by how much of that rest each explains.
//!
//! Everything works on *signatures*: a curve reduced to the mean τ and the mean vertical
//! displacement over [`BINS`] equal bins of horizontal displacement. Bin means rather than the
//! lab features: they are smooth in the parameters (finite differences are meaningful), whereas
//! the displacement at peak or the onset of dilation jump between recorded points; and a few
//! bins rather than every point, so that the packing covariance of the components can be
//! estimated from a handful of seeds. Several measurements are stacked into one vector (their
//! specimens are independent: the covariance is block-diagonal).
//!
//! The steps ([`diagnose`]):
//! 1. whitening: each component divided by the combined noise `σ = √(σp²·(1/r + 1/n) + σm²)`,
//!    `σp` the packing spread pooled over every configuration run on the same seeds (the
//!    deviations of each run from its configuration's seed mean: `k·(n − 1)` degrees of freedom
//!    for `k` configurations), `σm` the measured noise of a bin mean, `n` seeds and `r` the
//!    measured specimens (the model mean of `n` packings against the mean of `r` specimens, each
//!    with its packing luck; for one specimen `1 + 1/n`);
//! 2. the re-tuning, a ridge (Tikhonov) least squares: `min_c |r − S c|² + |c|²`, `S` the
//!    whitened responses of the named model parameters (finite differences seed by seed against
//!    the baseline on the same packing: common random numbers) to a step equal to each
//!    parameter's stated plausible calibration range (`parameters::prior_step`: sand friction
//!    ± 0.1 around Table 1's 0.55, stiffness ± 30 %), so `c` is in range units and the prior's
//!    scale is 1. Its minimum `rᵀ A r`, `A = (I + S Sᵀ)⁻¹`, prior term included, is the
//!    model-form χ²; changes far outside the plausible range cost their square and are not made;
//! 3. "nothing missing" when that χ² is below the 95 % quantile of its null distribution: the
//!    measurement is the model plus a re-tuning drawn from the prior plus noise, `r ~ N(0, M)`,
//!    `M = W + S Sᵀ`, `W` the correlation of the whitened noise (pooled packing covariance,
//!    block diagonal, and the measured noise); `rᵀ A r` is a weighted sum of χ²₁ variables with
//!    the eigenvalues of `A M` as weights, and Satterthwaite's `a·χ²_b` with the same mean
//!    (`tr AM`) and variance (`2 tr (AM)²`) gives the quantile;
//! 4. each candidate is run at two *amounts* `lo < hi` (amount 0 is the effect off, 1 its upper
//!    probe; [`crate::physics::effects::Axis`] maps amounts to values, linearly from an off at 0
//!    or at a factor's 1, through the inverse for a strength whose off is +∞); its whitened
//!    response as a function of the amount `p` is the piecewise-linear interpolation through
//!    `(0, 0)`, `(lo, Δlo)`, `(hi, Δhi)` (seed means of per-seed differences), extrapolated
//!    along the last segment up to the candidate's `max`. A 1-D fit (a grid of [`GRID`] values and golden section) minimises the ridge
//!    χ² of `r − Δ(p)`, re-tuning re-solved at each `p`; the explained share is
//!    `(χ²_mf − χ²_after)/χ²_mf` clamped to [0, 1], and the fitted `p` is the diagnosis' own
//!    estimate of the missing parameter. Uncertainties (shares, `p`) and P(first) by a seeded
//!    bootstrap over the seeds (and the measured noise), every fit re-done per draw;
//! 5. twins: candidates whose responses at their fitted values (at `hi` when the fit is 0),
//!    each orthogonalised to the re-tunable span, have `|cos| ≥` [`TWIN_COS`] cannot be told
//!    apart on this data;
//! 6. whether the top candidate explains what is missing: its ridge χ² after against the same
//!    null with its amplitude profiled out (`A − A u uᵀ A / uᵀ A u`, `u` its response at the
//!    fitted value).

use nalgebra::{DMatrix, DVector};
use serde::Serialize;

/// Bins of horizontal displacement per signature half (τ, then vertical displacement).
pub const BINS: usize = 4;

/// Two candidates are indistinguishable when their orthogonalised responses have |cos| at least
/// this: the part of one response not along the other is then ≤ sin(acos 0.9) = 44 % of it,
/// within the per-candidate uncertainty of the shares seen with 3 seeds (±0.1–0.3).
pub const TWIN_COS: f64 = 0.9;

/// Bootstrap draws for the uncertainties.
pub const DRAWS: usize = 400;

/// A curve's signature on `grid` (resampled): mean τ over each of [`BINS`] equal bins of the
/// grid, then the mean vertical displacement over the same bins.
pub fn signature(c: &super::lab::Curve, grid: &[f64]) -> Vec<f64> {
    let r = super::lab::resample(c, grid);
    let n = grid.len();
    let mut out = Vec::with_capacity(2 * BINS);
    for which in [&r.tau, &r.dv] {
        for b in 0..BINS {
            let (lo, hi) = (b * n / BINS, ((b + 1) * n / BINS).max(b * n / BINS + 1));
            out.push(which[lo..hi].iter().sum::<f64>() / (hi - lo) as f64);
        }
    }
    out
}

/// The measured noise of each signature component: a bin mean of `m` recorded points with
/// independent noise has σ/√m.
pub fn signature_noise(sd_tau: f64, sd_dv: f64, points: usize) -> Vec<f64> {
    let m = (points / BINS).max(1) as f64;
    let mut v = vec![sd_tau / m.sqrt(); BINS];
    v.extend(vec![sd_dv / m.sqrt(); BINS]);
    v
}

/// A re-tunable model parameter run on every seed, changed by `step` from its value: the step is
/// the parameter's stated plausible calibration range (see
/// [`crate::physics::effects::parameters::prior_step`]), so that the ridge prior has scale 1 in
/// step units.
#[derive(Debug, Clone)]
pub struct Probe {
    pub name: String,
    pub step: f64,
    /// Stacked signature per seed (same seed order as the baseline).
    pub runs: Vec<Vec<f64>>,
}

/// A candidate effect run on every seed at two amounts `0 < lo < hi` (amount 0 is its off; see
/// [`crate::physics::effects::Axis`], which maps amounts to the parameter's values).
#[derive(Debug, Clone)]
pub struct Candidate {
    pub name: String,
    pub axis: crate::physics::effects::Axis,
    pub lo: f64,
    pub hi: f64,
    /// Largest amount the 1-D fit may take.
    pub max: f64,
    /// Stacked signature per seed at `lo` and at `hi`.
    pub runs_lo: Vec<Vec<f64>>,
    pub runs_hi: Vec<Vec<f64>>,
}

/// Everything the diagnosis needs.
#[derive(Debug, Clone)]
pub struct Inputs {
    pub measured: Vec<f64>,
    pub measured_sd: Vec<f64>,
    /// Baseline signature per seed.
    pub baseline: Vec<Vec<f64>>,
    pub tunables: Vec<Probe>,
    pub candidates: Vec<Candidate>,
    /// Lengths of the stacked blocks (one per measurement); components of different blocks are
    /// independent.
    pub blocks: Vec<usize>,
    /// Measured specimens (replicates) of each block.
    pub replicates: Vec<usize>,
}

#[derive(Debug, Clone, Serialize)]
pub struct Retune {
    pub name: String,
    /// The ridge re-tuning's parameter change, in the parameter's units.
    pub change: f64,
    /// The same in units of the stated plausible range (the prior's 1σ).
    pub in_range_units: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct CandidateRow {
    pub name: String,
    /// Share of the model-form χ² explained at the fitted value, and its bootstrap sd.
    pub share: f64,
    pub share_sd: f64,
    /// Fraction of bootstrap draws in which it ranks first.
    pub p_first: f64,
    /// The 1-D fit: the candidate's amount that explains most (0: off; 1: the upper probe),
    /// ± its bootstrap sd.
    pub amount: f64,
    pub amount_sd: f64,
    /// The same as the parameter's value (SI; +∞ for a strength at amount 0), ± the amount's sd
    /// carried over by the axis' slope.
    pub value: f64,
    pub value_sd: f64,
    /// Ridge χ² left with this candidate at its fitted value.
    pub chi2_after: f64,
    /// Whitened length of its response at `hi`, orthogonalised to the re-tunable span.
    pub visibility: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct Twin {
    pub a: String,
    pub b: String,
    pub cos: f64,
}

/// The outcome.
#[derive(Debug, Clone, Serialize)]
pub struct Diagnosis {
    pub components: usize,
    pub seeds: usize,
    /// χ² of the whole whitened residual and the ridge (model-form) χ² after re-tuning, prior
    /// term included.
    pub chi2_total: f64,
    pub chi2_model_form: f64,
    /// Share of the residual's χ² that re-tuning absorbs.
    pub absorbed_share: f64,
    /// 95 % quantile of the model-form χ² under "nothing missing" (Satterthwaite).
    pub threshold: f64,
    pub dof: f64,
    pub retune: Vec<Retune>,
    /// Sorted by share, largest first.
    pub candidates: Vec<CandidateRow>,
    pub twins: Vec<Twin>,
    pub nothing_missing: bool,
    /// The top candidate leaves a ridge χ² within its own noise quantile.
    pub top_explains: bool,
    /// That quantile.
    pub top_threshold: f64,
}

impl Diagnosis {
    /// The one-paragraph answer.
    pub fn verdict(&self) -> String {
        if self.nothing_missing {
            return format!(
                "nothing missing: the model-form χ² = {:.1} (ridge re-tuning, prior included) is within the noise (95 % quantile {:.1}); re-tuning the existing parameters absorbs {:.0} % of the residual's χ² = {:.1}",
                self.chi2_model_form,
                self.threshold,
                100.0 * self.absorbed_share,
                self.chi2_total
            );
        }
        let Some(top) = self.candidates.first() else {
            return "something is missing (the model-form residual is outside the noise), and no candidate was given".into();
        };
        let twins: Vec<&str> = self
            .twins
            .iter()
            .filter_map(|t| {
                if t.a == top.name {
                    Some(t.b.as_str())
                } else if t.b == top.name {
                    Some(t.a.as_str())
                } else {
                    None
                }
            })
            .collect();
        let mut s = format!(
            "missing: {} = {:.3e} ± {:.1e} explains {:.0} ± {:.0} % of the model-form χ² (ranked first in {:.0} % of the bootstrap draws; χ² {:.1} → {:.1}, noise quantile {:.1})",
            top.name,
            top.value,
            top.value_sd,
            100.0 * top.share,
            100.0 * top.share_sd,
            100.0 * top.p_first,
            self.chi2_model_form,
            top.chi2_after,
            self.top_threshold
        );
        if !twins.is_empty() {
            s.push_str(&format!(
                "; indistinguishable on this data from {} (collinear responses)",
                twins.join(", ")
            ));
        }
        if !self.top_explains {
            s.push_str(
                "; a residual outside the noise remains: part of what is missing is not among the candidates",
            );
        }
        s
    }
}

fn mean_of(v: &[&Vec<f64>]) -> DVector<f64> {
    let d = v[0].len();
    let mut m = DVector::zeros(d);
    for x in v {
        m += DVector::from_column_slice(x);
    }
    m / v.len() as f64
}

/// Orthonormal basis of the column span of `s` (SVD; singular values below 1e-9 of the largest
/// are dropped), `d × r`.
fn span_basis(s: &DMatrix<f64>) -> DMatrix<f64> {
    if s.ncols() == 0 {
        return DMatrix::zeros(s.nrows(), 0);
    }
    let svd = s.clone().svd(true, false);
    let Some(u) = svd.u else {
        return DMatrix::zeros(s.nrows(), 0);
    };
    let smax = svd.singular_values.max();
    let keep: Vec<usize> = (0..svd.singular_values.len())
        .filter(|&k| svd.singular_values[k] > 1e-9 * smax && smax > 0.0)
        .collect();
    DMatrix::from_fn(s.nrows(), keep.len(), |i, j| u[(i, keep[j])])
}

fn project_off(u: &DMatrix<f64>, v: &DVector<f64>) -> DVector<f64> {
    if u.ncols() == 0 {
        return v.clone();
    }
    v - u * (u.transpose() * v)
}

/// The ridge re-tuning: `min_c |x − S c|² + |c|²` = `xᵀ A x` with `A = (I + S Sᵀ)⁻¹`, and
/// `c = (SᵀS + I)⁻¹ Sᵀ x`.
struct Ridge {
    s: DMatrix<f64>,
    a: DMatrix<f64>,
    /// `(SᵀS + I)⁻¹ Sᵀ`.
    solve: DMatrix<f64>,
}

impl Ridge {
    fn new(s: DMatrix<f64>) -> Ridge {
        let d = s.nrows();
        let k = s.ncols();
        let a = (DMatrix::identity(d, d) + &s * s.transpose())
            .try_inverse()
            .unwrap_or_else(|| DMatrix::identity(d, d));
        let solve = (s.transpose() * &s + DMatrix::identity(k, k))
            .try_inverse()
            .map(|m| m * s.transpose())
            .unwrap_or_else(|| DMatrix::zeros(k, d));
        Ridge { s, a, solve }
    }
    fn chi2(&self, x: &DVector<f64>) -> f64 {
        x.dot(&(&self.a * x))
    }
    fn coef(&self, x: &DVector<f64>) -> DVector<f64> {
        &self.solve * x
    }
}

/// A candidate's whitened mean response per unit of nothing: at `lo` and at `hi`.
struct Response {
    lo: f64,
    hi: f64,
    max: f64,
    d_lo: DVector<f64>,
    d_hi: DVector<f64>,
}

impl Response {
    /// The piecewise-linear response through (0, 0), (lo, Δlo), (hi, Δhi), extrapolated above
    /// `hi` along the last segment.
    fn at(&self, p: f64) -> DVector<f64> {
        if p <= self.lo {
            &self.d_lo * (p / self.lo)
        } else {
            let t = (p - self.lo) / (self.hi - self.lo);
            &self.d_lo + (&self.d_hi - &self.d_lo) * t
        }
    }
    /// (value, χ² after) of the 1-D fit: a grid of [`GRID`] values on `[0, max]`, then golden
    /// section on the grid cell either side of the best.
    fn fit(&self, r: &DVector<f64>, ridge: &Ridge) -> (f64, f64) {
        let f = |p: f64| ridge.chi2(&(r - self.at(p)));
        let h = self.max / (GRID - 1) as f64;
        let (mut best, mut fb) = (0.0, f(0.0));
        for k in 1..GRID {
            let p = k as f64 * h;
            let v = f(p);
            if v < fb {
                (best, fb) = (p, v);
            }
        }
        let (mut a, mut b) = ((best - h).max(0.0), (best + h).min(self.max));
        let g = 0.5 * (5f64.sqrt() - 1.0);
        let (mut x1, mut x2) = (b - g * (b - a), a + g * (b - a));
        let (mut f1, mut f2) = (f(x1), f(x2));
        for _ in 0..40 {
            if f1 < f2 {
                b = x2;
                (x2, f2) = (x1, f1);
                x1 = b - g * (b - a);
                f1 = f(x1);
            } else {
                a = x1;
                (x1, f1) = (x2, f2);
                x2 = a + g * (b - a);
                f2 = f(x2);
            }
        }
        let (xm, fm) = if f1 < f2 { (x1, f1) } else { (x2, f2) };
        if fm < fb {
            (xm, fm)
        } else {
            (best, fb)
        }
    }
}

/// Grid points of the 1-D candidate fit.
pub const GRID: usize = 61;

/// One evaluation on a given set of seed indices (the bootstrap resamples them).
struct Eval {
    r: DVector<f64>,
    ridge: Ridge,
    responses: Vec<Response>,
}

fn evaluate(inp: &Inputs, sigma: &DVector<f64>, idx: &[usize], r_extra: &DVector<f64>) -> Eval {
    let base: Vec<&Vec<f64>> = idx.iter().map(|&k| &inp.baseline[k]).collect();
    let b = mean_of(&base);
    let meas = DVector::from_column_slice(&inp.measured);
    let r = (meas - &b).component_div(sigma) + r_extra;
    let response = |runs: &[Vec<f64>]| -> DVector<f64> {
        let mut m = DVector::zeros(sigma.len());
        for &k in idx {
            m +=
                DVector::from_column_slice(&runs[k]) - DVector::from_column_slice(&inp.baseline[k]);
        }
        (m / idx.len() as f64).component_div(sigma)
    };
    let cols: Vec<DVector<f64>> = inp.tunables.iter().map(|p| response(&p.runs)).collect();
    let s = if cols.is_empty() {
        DMatrix::zeros(sigma.len(), 0)
    } else {
        DMatrix::from_columns(&cols)
    };
    let responses = inp
        .candidates
        .iter()
        .map(|c| Response {
            lo: c.lo,
            hi: c.hi,
            max: c.max,
            d_lo: response(&c.runs_lo),
            d_hi: response(&c.runs_hi),
        })
        .collect();
    Eval {
        r,
        ridge: Ridge::new(s),
        responses,
    }
}

/// (share, value, χ² after) of each candidate's 1-D fit.
fn fits(e: &Eval) -> (f64, Vec<(f64, f64, f64)>) {
    let mf = e.ridge.chi2(&e.r);
    let rows = e
        .responses
        .iter()
        .map(|c| {
            let (p, after) = c.fit(&e.r, &e.ridge);
            let share = if mf > 0.0 {
                ((mf - after) / mf).clamp(0.0, 1.0)
            } else {
                0.0
            };
            (share, p, after)
        })
        .collect();
    (mf, rows)
}

/// The 95 % quantile of χ² with `b` degrees of freedom (Wilson–Hilferty; 2.4 % low at b = 1, within 1 % for b ≥ 5).
pub fn chi2_95(b: f64) -> f64 {
    if b <= 0.0 {
        return 0.0;
    }
    let z = 1.644_853_6;
    let h = 2.0 / (9.0 * b);
    b * (1.0 - h + z * h.sqrt()).powi(3)
}

/// Satterthwaite's 95 % quantile of `xᵀ A x`, `x ~ N(0, M)`: (quantile, degrees of freedom).
fn null_quantile(a: &DMatrix<f64>, m: &DMatrix<f64>) -> (f64, f64) {
    let am = a * m;
    let s1 = am.trace();
    let s2 = (&am * &am).trace();
    if s1 <= 0.0 || s2 <= 0.0 {
        return (0.0, 0.0);
    }
    let sc = s2 / s1;
    let b = s1 * s1 / s2;
    (sc * chi2_95(b), b)
}

/// Runs the diagnosis. `seed` seeds the bootstrap (same seed → same numbers).
pub fn diagnose(inp: &Inputs, seed: u64) -> Diagnosis {
    use rand::{Rng, SeedableRng};
    let n = inp.baseline.len();
    let d = inp.measured.len();
    // Pooled packing covariance: deviations of every configuration's runs from its seed mean.
    let mut configs: Vec<&Vec<Vec<f64>>> = vec![&inp.baseline];
    configs.extend(inp.tunables.iter().map(|p| &p.runs));
    for c in &inp.candidates {
        configs.push(&c.runs_lo);
        configs.push(&c.runs_hi);
    }
    let mut cov = DMatrix::zeros(d, d);
    let mut dof = 0usize;
    for runs in &configs {
        if runs.len() < 2 {
            continue;
        }
        let m = mean_of(&runs.iter().collect::<Vec<_>>());
        for x in runs.iter() {
            let dv = DVector::from_column_slice(x) - &m;
            cov += &dv * dv.transpose();
        }
        dof += runs.len() - 1;
    }
    if dof > 0 {
        cov /= dof as f64;
    }
    // Different measurements are different specimens: no covariance between blocks.
    let mut block = vec![0usize; d];
    let mut at = 0;
    for (k, &len) in inp.blocks.iter().enumerate() {
        for b in block.iter_mut().skip(at).take(len) {
            *b = k;
        }
        at += len;
    }
    for i in 0..d {
        for j in 0..d {
            if block[i] != block[j] {
                cov[(i, j)] = 0.0;
            }
        }
    }
    // The packing luck of the difference: σp²·(1/r + 1/n) per block.
    let luck: Vec<f64> = block
        .iter()
        .map(|&b| super::lab::packing_luck(inp.replicates.get(b).copied().unwrap_or(1), n))
        .collect();
    let msd = DVector::from_column_slice(&inp.measured_sd);
    let sigma = DVector::from_fn(d, |i, _| {
        (cov[(i, i)] * luck[i] + msd[i] * msd[i]).sqrt().max(1e-300)
    });
    let w = DMatrix::from_fn(d, d, |i, j| {
        let m = if i == j { msd[i] * msd[i] } else { 0.0 };
        // Within a block both components carry the same weight.
        (cov[(i, j)] * luck[i] + m) / (sigma[i] * sigma[j])
    });
    let all: Vec<usize> = (0..n).collect();
    let e = evaluate(inp, &sigma, &all, &DVector::zeros(d));
    // Null: measured = model + a re-tuning drawn from the prior (c ~ N(0, I) in step units) +
    // noise, so r ~ N(0, W + S Sᵀ) and the ridge χ² is rᵀ A r.
    let m_null = &w + &e.ridge.s * e.ridge.s.transpose();
    let (threshold, qdof) = null_quantile(&e.ridge.a, &m_null);
    let (chi2_mf, fit0) = fits(&e);
    let nc = inp.candidates.len();
    // Bootstrap: seeds resampled with replacement, the measured noise redrawn, the ridge and
    // every 1-D fit re-done per draw.
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed ^ 0xd1a6_0000);
    let mut shares = vec![Vec::new(); nc];
    let mut values = vec![Vec::new(); nc];
    let mut first = vec![0usize; nc];
    for _ in 0..DRAWS {
        let idx: Vec<usize> = (0..n).map(|_| rng.gen_range(0..n)).collect();
        let extra = DVector::from_fn(d, |i, _| {
            let (u1, u2): (f64, f64) = (rng.gen::<f64>().max(1e-300), rng.gen());
            msd[i] / sigma[i] * (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
        });
        let eb = evaluate(inp, &sigma, &idx, &extra);
        let (_, fb) = fits(&eb);
        let mut best = (f64::NEG_INFINITY, 0);
        for (j, &(s, p, _)) in fb.iter().enumerate() {
            shares[j].push(s);
            values[j].push(p);
            if s > best.0 {
                best = (s, j);
            }
        }
        if nc > 0 {
            first[best.1] += 1;
        }
    }
    // Responses at the fitted values (at `hi` when the fit is 0), off the re-tunable span.
    let basis = span_basis(&e.ridge.s);
    let at_fit: Vec<DVector<f64>> = (0..nc)
        .map(|j| {
            let p = if fit0[j].1 > 0.0 {
                fit0[j].1
            } else {
                e.responses[j].hi
            };
            project_off(&basis, &e.responses[j].at(p))
        })
        .collect();
    let mut rows: Vec<CandidateRow> = (0..nc)
        .map(|j| {
            let (s, p, after) = fit0[j];
            let axis = &inp.candidates[j].axis;
            let sd = super::lab::mean_std(&values[j]).1;
            CandidateRow {
                name: inp.candidates[j].name.clone(),
                share: s,
                share_sd: super::lab::mean_std(&shares[j]).1,
                p_first: first[j] as f64 / DRAWS as f64,
                amount: p,
                amount_sd: sd,
                value: axis.value(p),
                // No spread is no spread, also where the axis is infinitely steep (a strength at
                // amount 0, whose value is +∞).
                value_sd: if sd == 0.0 { 0.0 } else { axis.slope(p) * sd },
                chi2_after: after,
                visibility: project_off(&basis, &e.responses[j].d_hi).norm(),
            }
        })
        .collect();
    let mut twins = Vec::new();
    for i in 0..nc {
        for j in i + 1..nc {
            let (a, b) = (&at_fit[i], &at_fit[j]);
            let den = a.norm() * b.norm();
            if den > 0.0 {
                let cos = a.dot(b) / den;
                if cos.abs() >= TWIN_COS {
                    twins.push(Twin {
                        a: inp.candidates[i].name.clone(),
                        b: inp.candidates[j].name.clone(),
                        cos,
                    });
                }
            }
        }
    }
    rows.sort_by(|a, b| b.share.total_cmp(&a.share));
    let nothing_missing = chi2_mf <= threshold;
    // Whether the top candidate leaves a residual within the noise: the same null with its
    // amplitude (along its response at the fitted value) profiled out of the quadratic form.
    let (top_explains, top_threshold) = match rows.first() {
        Some(top) if top.share > 0.0 => {
            let j = inp
                .candidates
                .iter()
                .position(|c| c.name == top.name)
                .unwrap_or(0);
            let u = e.responses[j].at(top.amount);
            let au = &e.ridge.a * &u;
            let uau = u.dot(&au);
            let a2 = if uau > 0.0 {
                &e.ridge.a - &au * au.transpose() / uau
            } else {
                e.ridge.a.clone()
            };
            let (t2, _) = null_quantile(&a2, &m_null);
            (top.chi2_after <= t2, t2)
        }
        _ => (false, threshold),
    };
    let coef = e.ridge.coef(&e.r);
    let retune = inp
        .tunables
        .iter()
        .enumerate()
        .map(|(k, p)| {
            let c = coef.get(k).copied().unwrap_or(0.0);
            Retune {
                name: p.name.clone(),
                change: c * p.step,
                in_range_units: c,
            }
        })
        .collect();
    let chi2_total = e.r.norm_squared();
    Diagnosis {
        components: d,
        seeds: n,
        chi2_total,
        chi2_model_form: chi2_mf,
        absorbed_share: if chi2_total > 0.0 {
            (1.0 - chi2_mf / chi2_total).max(0.0)
        } else {
            0.0
        },
        threshold,
        dof: qdof,
        retune,
        candidates: rows,
        twins,
        nothing_missing,
        top_explains,
        top_threshold,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Seeds: a baseline with packing noise; a tunable with response t, candidates with
    /// responses c1 (independent of t), c2 = c1 (a twin), c3 ∝ t (absorbed).
    fn inputs(measured_shift: &[f64]) -> Inputs {
        let d = 8;
        let noise = |s: usize, i: usize| ((s * 7 + i * 3) % 5) as f64 * 0.1 - 0.2;
        let t: Vec<f64> = (0..d).map(|i| if i < 4 { 1.0 } else { 0.0 }).collect();
        let c1: Vec<f64> = (0..d)
            .map(|i| if i >= 4 { (i - 3) as f64 } else { 0.0 })
            .collect();
        let base: Vec<Vec<f64>> = (0..4)
            .map(|s| (0..d).map(|i| 10.0 + noise(s, i)).collect())
            .collect();
        let with = |r: &[f64]| -> Vec<Vec<f64>> {
            base.iter()
                .map(|b| b.iter().zip(r).map(|(x, y)| x + y).collect())
                .collect()
        };
        let c3: Vec<f64> = t.iter().map(|x| 2.0 * x).collect();
        Inputs {
            measured: (0..d).map(|i| 10.0 + measured_shift[i]).collect(),
            measured_sd: vec![0.01; d],
            baseline: base.clone(),
            tunables: vec![Probe {
                name: "t".into(),
                step: 0.1,
                runs: with(&t),
            }],
            candidates: [("c1", &c1), ("c2", &c1), ("c3", &c3)]
                .iter()
                .map(|(name, resp)| Candidate {
                    name: name.to_string(),
                    axis: crate::physics::effects::Axis {
                        off: crate::physics::effects::Off::Zero,
                        probe: 1.0,
                    },
                    lo: 1.0 / 3.0,
                    hi: 1.0,
                    max: 3.0,
                    runs_lo: with(&resp.iter().map(|x| x / 3.0).collect::<Vec<_>>()),
                    runs_hi: with(resp),
                })
                .collect(),
            blocks: vec![d],
            replicates: vec![1],
        }
    }

    #[test]
    fn a_missing_effect_is_found_and_its_twin_flagged() {
        // The measurement: baseline + 3·t (absorbable) + 0.5·c1 (model form).
        let shift: Vec<f64> = (0..8)
            .map(|i| if i < 4 { 3.0 } else { 0.5 * (i - 3) as f64 })
            .collect();
        let dg = diagnose(&inputs(&shift), 1);
        assert!(!dg.nothing_missing, "{}", dg.verdict());
        assert!(dg.candidates[0].name == "c1" || dg.candidates[0].name == "c2");
        // c1's response is exactly the model-form residual (up to the packing mean): share ≈ 1.
        assert!(dg.candidates[0].share > 0.9, "{:?}", dg.candidates);
        // The 1-D fit recovers the hidden amplitude 0.5 (golden section to ≪ 1 %; the packing
        // means differ from 0 by ≤ 0.02).
        assert!(
            (dg.candidates[0].value - 0.5).abs() < 0.05,
            "{:?}",
            dg.candidates
        );
        // c3 lies in the re-tunable span: only the prior's cost is left for it to save.
        let c3 = dg.candidates.iter().find(|c| c.name == "c3").unwrap();
        assert!(c3.share < 0.05 && c3.visibility < 1e-9, "{c3:?}");
        assert_eq!(dg.twins.len(), 1);
        assert!(dg.twins[0].cos > 0.999);
        // Re-tuning: Δ = 3 steps of 0.1 (the ridge shrinks it by |S|²/(|S|² + 1), ≈ 1 % here).
        assert!((dg.retune[0].change - 0.3).abs() < 0.05, "{:?}", dg.retune);
        assert!(dg.verdict().contains("indistinguishable"));
    }

    #[test]
    fn an_absorbable_residual_is_nothing_missing() {
        let shift: Vec<f64> = (0..8).map(|i| if i < 4 { 3.0 } else { 0.0 }).collect();
        let dg = diagnose(&inputs(&shift), 1);
        assert!(dg.nothing_missing, "{}", dg.verdict());
        assert!(dg.absorbed_share > 0.9);
    }

    /// Three measured specimens are a mean with its own packing luck σp²/3, not one more draw
    /// σp²: with the measured noise negligible (0.01 against a packing spread of ~0.15) the whole
    /// χ² grows by (1 + 1/n)/(1/3 + 1/n) = 2.14 for n = 4 seeds (to the noise's ~1 % share).
    #[test]
    fn replicates_narrow_the_packing_term() {
        let shift: Vec<f64> = (0..8).map(|i| 0.3 * i as f64).collect();
        let one = diagnose(&inputs(&shift), 1);
        let mut three = inputs(&shift);
        three.replicates = vec![3];
        let three = diagnose(&three, 1);
        let ratio = three.chi2_total / one.chi2_total;
        assert!(
            (ratio / (1.25 / (1.0 / 3.0 + 0.25)) - 1.0).abs() < 0.02,
            "{ratio}"
        );
    }

    #[test]
    fn chi2_quantiles() {
        // Tabulated 95 % quantiles: 3.841 (1), 11.07 (5), 18.31 (10).
        // (Wilson–Hilferty is 2.4 % low at one degree of freedom, better than 1 % from 5 on.)
        assert!((chi2_95(1.0) / 3.841 - 1.0).abs() < 0.03);
        assert!((chi2_95(5.0) / 11.07 - 1.0).abs() < 0.01);
        assert!((chi2_95(10.0) / 18.31 - 1.0).abs() < 0.01);
    }
}

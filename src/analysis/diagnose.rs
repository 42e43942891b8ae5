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
//! 1. whitening: each component divided by the combined noise `σ = √(σp²·(1 + 1/n) + σm²)`, `σp`
//!    the packing spread pooled over every configuration run on the same seeds (the deviations
//!    of each run from its configuration's seed mean: `k·(n − 1)` degrees of freedom for `k`
//!    configurations), `σm` the measured noise of a bin mean, `n` seeds (the model mean of `n`
//!    packings against one more specimen);
//! 2. the re-tunable span: the whitened responses of the named model parameters (finite
//!    differences, seed by seed against the baseline on the same packing: common random
//!    numbers); the residual projected off their span (SVD) is the model-form residual;
//! 3. "nothing missing" when its χ² is below the 95 % quantile of its null distribution: under
//!    the null the whitened residual has the correlation of the packing noise (pooled, block
//!    diagonal), so `|P⊥ r|²` is a weighted sum of χ²₁ variables with weights the eigenvalues of
//!    `P⊥ W P⊥`; Satterthwaite's `a·χ²_b` with the same mean and variance gives the quantile;
//! 4. each candidate's whitened response orthogonalised to the span; the share of the model-form
//!    residual it explains is `cos²` between the two (0 when the best amplitude is negative: the
//!    effect would have to be switched on with a negative strength); its uncertainty by a seeded
//!    bootstrap over the seeds (and the measured noise); P(first) = how often it ranks first;
//! 5. twins: candidates whose orthogonalised responses have `|cos| ≥` [`TWIN_COS`] cannot be told
//!    apart on this data.

//!
//! Known limits: the responses are linear (one probe per candidate, one step per parameter). A
//! strongly non-linear candidate (rolling resistance on the micro specimen: μr 0.2 raises the
//! peak several times more than 0.15) can point away from a measured residual made at another
//! value, and the re-tuning is unconstrained (it may ask for parameter changes far outside any
//! plausible range, absorbing what a candidate should explain). A prior on the re-tuning (ridge
//! with the step as scale) and a second probe per candidate are the next steps.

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

/// A configuration run on every seed: a model parameter changed by `step`, or a candidate
/// switched on at `step` (its probe value).
#[derive(Debug, Clone)]
pub struct Probe {
    pub name: String,
    pub step: f64,
    /// Stacked signature per seed (same seed order as the baseline).
    pub runs: Vec<Vec<f64>>,
}

/// Everything the diagnosis needs.
#[derive(Debug, Clone)]
pub struct Inputs {
    pub measured: Vec<f64>,
    pub measured_sd: Vec<f64>,
    /// Baseline signature per seed.
    pub baseline: Vec<Vec<f64>>,
    pub tunables: Vec<Probe>,
    pub candidates: Vec<Probe>,
    /// Lengths of the stacked blocks (one per measurement); components of different blocks are
    /// independent.
    pub blocks: Vec<usize>,
}

#[derive(Debug, Clone, Serialize)]
pub struct Retune {
    pub name: String,
    /// The parameter change that absorbs most of the residual (linear, from the probe step).
    pub change: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct CandidateRow {
    pub name: String,
    /// Share of the model-form residual explained (cos²), and its bootstrap standard deviation.
    pub share: f64,
    pub share_sd: f64,
    /// Fraction of bootstrap draws in which it ranks first.
    pub p_first: f64,
    /// Best amplitude in units of the probe response (1 = the probe value explains it), ± sd.
    pub amplitude: f64,
    pub amplitude_sd: f64,
    /// χ² of the model-form residual left after this candidate at its best amplitude.
    pub chi2_after: f64,
    /// Whitened length of its orthogonalised response (how visible it is at the probe value).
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
    /// χ² of the whole whitened residual and of its model-form part.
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
    /// The top candidate leaves a model-form residual within the noise.
    pub top_explains: bool,
}

impl Diagnosis {
    /// The one-paragraph answer.
    pub fn verdict(&self) -> String {
        if self.nothing_missing {
            return format!(
                "nothing missing: the model-form residual χ² = {:.1} is within the noise (95 % quantile {:.1}); re-tuning the existing parameters absorbs {:.0} % of the residual's χ² = {:.1}",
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
            "missing: {} explains {:.0} ± {:.0} % of the model-form residual (ranked first in {:.0} % of the bootstrap draws; χ² {:.1} → {:.1}, noise quantile {:.1})",
            top.name,
            100.0 * top.share,
            100.0 * top.share_sd,
            100.0 * top.p_first,
            self.chi2_model_form,
            top.chi2_after,
            self.threshold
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
    let u = svd.u.expect("u requested");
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

/// One evaluation on a given set of seed indices (the bootstrap resamples them).
struct Eval {
    r_perp: DVector<f64>,
    chi2_total: f64,
    coef: DVector<f64>,
    /// Orthogonalised candidate responses.
    c_perp: Vec<DVector<f64>>,
    basis: DMatrix<f64>,
}

fn evaluate(inp: &Inputs, sigma: &DVector<f64>, idx: &[usize], r_extra: &DVector<f64>) -> Eval {
    let base: Vec<&Vec<f64>> = idx.iter().map(|&k| &inp.baseline[k]).collect();
    let b = mean_of(&base);
    let meas = DVector::from_column_slice(&inp.measured);
    let r = (meas - &b).component_div(sigma) + r_extra;
    let response = |p: &Probe| -> DVector<f64> {
        let mut m = DVector::zeros(sigma.len());
        for &k in idx {
            m += DVector::from_column_slice(&p.runs[k])
                - DVector::from_column_slice(&inp.baseline[k]);
        }
        (m / idx.len() as f64).component_div(sigma)
    };
    let s = DMatrix::from_columns(&inp.tunables.iter().map(response).collect::<Vec<_>>());
    let s = if inp.tunables.is_empty() {
        DMatrix::zeros(sigma.len(), 0)
    } else {
        s
    };
    let basis = span_basis(&s);
    let r_perp = project_off(&basis, &r);
    let coef = if s.ncols() > 0 {
        s.clone()
            .svd(true, true)
            .solve(&r, 1e-12)
            .unwrap_or_else(|_| DVector::zeros(s.ncols()))
    } else {
        DVector::zeros(0)
    };
    let c_perp = inp
        .candidates
        .iter()
        .map(|p| project_off(&basis, &response(p)))
        .collect();
    Eval {
        chi2_total: r.norm_squared(),
        r_perp,
        coef,
        c_perp,
        basis,
    }
}

/// (share, amplitude, χ² after) of one orthogonalised response against the model-form residual.
fn explain(c: &DVector<f64>, r: &DVector<f64>) -> (f64, f64, f64) {
    let cc = c.norm_squared();
    let rr = r.norm_squared();
    if cc <= 0.0 || rr <= 0.0 {
        return (0.0, 0.0, rr);
    }
    let a = c.dot(r) / cc;
    if a <= 0.0 {
        return (0.0, a, rr);
    }
    let after = (r - c * a).norm_squared();
    (c.dot(r).powi(2) / (cc * rr), a, after)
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

/// Satterthwaite's 95 % quantile of `|P⊥ w|²`, `w ~ N(0, W)`: (quantile, degrees of freedom).
fn null_quantile(basis: &DMatrix<f64>, w: &DMatrix<f64>) -> (f64, f64) {
    let d = w.nrows();
    let p = DMatrix::identity(d, d) - basis * basis.transpose();
    let m = &p * w * &p;
    let m = (&m + m.transpose()) * 0.5;
    let ev = m.symmetric_eigenvalues();
    let (s1, s2): (f64, f64) = ev
        .iter()
        .filter(|&&l| l > 0.0)
        .fold((0.0, 0.0), |(a, b), &l| (a + l, b + l * l));
    if s1 <= 0.0 {
        return (0.0, 0.0);
    }
    let a = s2 / s1;
    let b = s1 * s1 / s2;
    (a * chi2_95(b), b)
}

/// Runs the diagnosis. `seed` seeds the bootstrap (same seed → same numbers).
pub fn diagnose(inp: &Inputs, seed: u64) -> Diagnosis {
    use rand::{Rng, SeedableRng};
    let n = inp.baseline.len();
    let d = inp.measured.len();
    // Pooled packing covariance: deviations of every configuration's runs from its seed mean.
    let mut configs: Vec<&Vec<Vec<f64>>> = vec![&inp.baseline];
    configs.extend(inp.tunables.iter().map(|p| &p.runs));
    configs.extend(inp.candidates.iter().map(|p| &p.runs));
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
    let widen = 1.0 + 1.0 / n.max(1) as f64;
    let msd = DVector::from_column_slice(&inp.measured_sd);
    let sigma = DVector::from_fn(d, |i, _| {
        (cov[(i, i)] * widen + msd[i] * msd[i]).sqrt().max(1e-300)
    });
    let w = DMatrix::from_fn(d, d, |i, j| {
        let m = if i == j { msd[i] * msd[i] } else { 0.0 };
        (cov[(i, j)] * widen + m) / (sigma[i] * sigma[j])
    });
    let all: Vec<usize> = (0..n).collect();
    let e = evaluate(inp, &sigma, &all, &DVector::zeros(d));
    let (threshold, qdof) = null_quantile(&e.basis, &w);
    let chi2_mf = e.r_perp.norm_squared();
    let nc = inp.candidates.len();
    // Bootstrap: seeds resampled with replacement, the measured noise redrawn.
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed ^ 0xd1a6_0000);
    let mut shares = vec![Vec::new(); nc];
    let mut amps = vec![Vec::new(); nc];
    let mut first = vec![0usize; nc];
    for _ in 0..DRAWS {
        let idx: Vec<usize> = (0..n).map(|_| rng.gen_range(0..n)).collect();
        let extra = DVector::from_fn(d, |i, _| {
            let (u1, u2): (f64, f64) = (rng.gen::<f64>().max(1e-300), rng.gen());
            msd[i] / sigma[i] * (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
        });
        let eb = evaluate(inp, &sigma, &idx, &extra);
        let mut best = (f64::NEG_INFINITY, 0);
        for j in 0..nc {
            let (s, a, _) = explain(&eb.c_perp[j], &eb.r_perp);
            shares[j].push(s);
            amps[j].push(a);
            if s > best.0 {
                best = (s, j);
            }
        }
        if nc > 0 {
            first[best.1] += 1;
        }
    }
    let mut rows: Vec<CandidateRow> = (0..nc)
        .map(|j| {
            let (s, a, after) = explain(&e.c_perp[j], &e.r_perp);
            CandidateRow {
                name: inp.candidates[j].name.clone(),
                share: s,
                share_sd: super::lab::mean_std(&shares[j]).1,
                p_first: first[j] as f64 / DRAWS as f64,
                amplitude: a,
                amplitude_sd: super::lab::mean_std(&amps[j]).1,
                chi2_after: after,
                visibility: e.c_perp[j].norm(),
            }
        })
        .collect();
    let mut twins = Vec::new();
    for i in 0..nc {
        for j in i + 1..nc {
            let (a, b) = (&e.c_perp[i], &e.c_perp[j]);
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
    // Whether the top candidate leaves a residual within the noise: the same test with its
    // response added to the re-tunable span.
    let top_explains = match rows.first() {
        Some(top) if top.share > 0.0 => {
            let j = inp
                .candidates
                .iter()
                .position(|c| c.name == top.name)
                .unwrap_or(0);
            let mut cols: Vec<DVector<f64>> = (0..e.basis.ncols())
                .map(|k| e.basis.column(k).into_owned())
                .collect();
            cols.push(e.c_perp[j].clone());
            let b2 = span_basis(&DMatrix::from_columns(&cols));
            let (t2, _) = null_quantile(&b2, &w);
            top.chi2_after <= t2
        }
        _ => false,
    };
    let retune = inp
        .tunables
        .iter()
        .enumerate()
        .map(|(k, p)| Retune {
            name: p.name.clone(),
            change: e.coef.get(k).copied().unwrap_or(0.0) * p.step,
        })
        .collect();
    Diagnosis {
        components: d,
        seeds: n,
        chi2_total: e.chi2_total,
        chi2_model_form: chi2_mf,
        absorbed_share: if e.chi2_total > 0.0 {
            1.0 - chi2_mf / e.chi2_total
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
            candidates: vec![
                Probe {
                    name: "c1".into(),
                    step: 1.0,
                    runs: with(&c1),
                },
                Probe {
                    name: "c2".into(),
                    step: 1.0,
                    runs: with(&c1),
                },
                Probe {
                    name: "c3".into(),
                    step: 1.0,
                    runs: with(&c3),
                },
            ],
            blocks: vec![d],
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
        assert!((dg.candidates[0].amplitude - 0.5).abs() < 0.1);
        // c3 lies in the re-tunable span: nothing of it is left.
        let c3 = dg.candidates.iter().find(|c| c.name == "c3").unwrap();
        assert!(c3.share < 1e-9 && c3.visibility < 1e-9);
        assert_eq!(dg.twins.len(), 1);
        assert!(dg.twins[0].cos > 0.999);
        // Re-tuning: Δ = 3 probe steps of 0.1.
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

    #[test]
    fn chi2_quantiles() {
        // Tabulated 95 % quantiles: 3.841 (1), 11.07 (5), 18.31 (10).
        // (Wilson–Hilferty is 2.4 % low at one degree of freedom, better than 1 % from 5 on.)
        assert!((chi2_95(1.0) / 3.841 - 1.0).abs() < 0.03);
        assert!((chi2_95(5.0) / 11.07 - 1.0).abs() < 0.01);
        assert!((chi2_95(10.0) / 18.31 - 1.0).abs() < 0.01);
    }
}

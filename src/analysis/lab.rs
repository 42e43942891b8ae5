//! A direct-shear curve read as a lab reads it, and a measured curve set against simulated ones.
//!
//! - [`features`]: peak τ and the horizontal displacement at peak, residual τ, pre-peak
//!   stiffness, onset of dilation, largest dilation rate and the dilation angle, final vertical
//!   displacement.
//! - [`phases`]: the test phases of a curve — pre-peak, peak, softening, residual.
//! - [`compare`]: measured (mean of replicates, with its noise) against simulated (mean over
//!   packings, with their spread) on a common horizontal-displacement grid; the features and
//!   the per-phase curve errors with the combined noise, and which of them lie outside it.
//! - [`envelope`]: the Mohr–Coulomb envelope `τ = c + σ·tan φ` through several tests.
//!
//! Units: SI throughout (m, Pa); vertical displacement dilation positive.

use serde::Serialize;

/// A direct-shear curve: horizontal displacement (increasing), shear stress, vertical
/// displacement (dilation positive).
#[derive(Debug, Clone, PartialEq, Default, Serialize, serde::Deserialize)]
pub struct Curve {
    pub dh: Vec<f64>,
    pub tau: Vec<f64>,
    pub dv: Vec<f64>,
}

/// The names and SI units of the features, in the order of [`Features::values`].
pub const FEATURES: [(&str, &str); 8] = [
    ("peak_tau", "Pa"),
    ("dh_at_peak", "m"),
    ("residual_tau", "Pa"),
    ("pre_peak_stiffness", "Pa/m"),
    ("dilation_onset_dh", "m"),
    ("max_dilation_rate", "1"),
    ("dilation_angle", "deg"),
    ("final_dv", "m"),
];

/// What a lab report gives for one curve.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Features {
    pub peak_tau: f64,
    pub dh_at_peak: f64,
    /// Mean τ over the last 20 % of the horizontal displacement.
    pub residual_tau: f64,
    /// Least-squares slope of τ against dh from the start up to half the peak.
    pub pre_peak_stiffness: f64,
    /// dh where the vertical displacement is lowest (contraction turns to dilation).
    pub dilation_onset_dh: f64,
    /// Largest dδv/dδh (least-squares slopes over windows of a tenth of the curve, ≥ 3 points).
    pub max_dilation_rate: f64,
    /// ψ = atan(max dδv/dδh), degrees (0 when the specimen only contracts).
    pub dilation_angle: f64,
    pub final_dv: f64,
}

impl Features {
    pub fn values(&self) -> [f64; 8] {
        [
            self.peak_tau,
            self.dh_at_peak,
            self.residual_tau,
            self.pre_peak_stiffness,
            self.dilation_onset_dh,
            self.max_dilation_rate,
            self.dilation_angle,
            self.final_dv,
        ]
    }
}

/// The features of a curve (at least 3 points).
pub fn features(c: &Curve) -> Features {
    let n = c.dh.len();
    let (mut kp, mut tp) = (0, f64::NEG_INFINITY);
    for (k, &t) in c.tau.iter().enumerate() {
        if t > tp {
            (kp, tp) = (k, t);
        }
    }
    let dh_end = c.dh[n - 1];
    let res: Vec<f64> = (0..n)
        .filter(|&k| c.dh[k] >= 0.8 * dh_end)
        .map(|k| c.tau[k])
        .collect();
    let residual_tau = res.iter().sum::<f64>() / res.len().max(1) as f64;
    let half = (0..=kp).find(|&k| c.tau[k] >= 0.5 * tp).unwrap_or(kp);
    let upto = half.max(1).min(n - 1);
    let pre_peak_stiffness = crate::analysis::fit::line(&c.dh[..=upto], &c.tau[..=upto])
        .map(|l| l.0)
        .unwrap_or(f64::NAN);
    let mut kmin = 0;
    for k in 0..n {
        if c.dv[k] < c.dv[kmin] {
            kmin = k;
        }
    }
    let w = (n / 10).max(3).min(n);
    let mut rate = f64::NEG_INFINITY;
    for k in 0..=(n - w) {
        if let Some((s, _)) = crate::analysis::fit::line(&c.dh[k..k + w], &c.dv[k..k + w]) {
            rate = rate.max(s);
        }
    }
    Features {
        peak_tau: tp,
        dh_at_peak: c.dh[kp],
        residual_tau,
        pre_peak_stiffness,
        dilation_onset_dh: c.dh[kmin],
        max_dilation_rate: rate,
        dilation_angle: rate.max(0.0).atan().to_degrees(),
        final_dv: c.dv[n - 1],
    }
}

/// Linear interpolation of `(x, y)` (x increasing) at `t`, clamped to the ends.
pub fn interp(x: &[f64], y: &[f64], t: f64) -> f64 {
    let n = x.len();
    if t <= x[0] {
        return y[0];
    }
    if t >= x[n - 1] {
        return y[n - 1];
    }
    let k = x.partition_point(|&v| v <= t).max(1);
    let f = (t - x[k - 1]) / (x[k] - x[k - 1]);
    y[k - 1] + f * (y[k] - y[k - 1])
}

/// The curve resampled on `grid`.
pub fn resample(c: &Curve, grid: &[f64]) -> Curve {
    Curve {
        dh: grid.to_vec(),
        tau: grid.iter().map(|&t| interp(&c.dh, &c.tau, t)).collect(),
        dv: grid.iter().map(|&t| interp(&c.dh, &c.dv, t)).collect(),
    }
}

/// A test phase.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Phase {
    PrePeak,
    Peak,
    Softening,
    Residual,
}

impl Phase {
    pub const ALL: [Phase; 4] = [
        Phase::PrePeak,
        Phase::Peak,
        Phase::Softening,
        Phase::Residual,
    ];
    pub fn key(self) -> &'static str {
        match self {
            Phase::PrePeak => "pre_peak",
            Phase::Peak => "peak",
            Phase::Softening => "softening",
            Phase::Residual => "residual",
        }
    }
}

/// The phases of a curve as index ranges `[start, end)` of its points: pre-peak up to the first
/// point at 90 % of the peak; peak while τ stays at ≥ 90 % of it after the maximum; residual over
/// the last 20 % of the displacement (after the peak phase); softening in between. A phase may
/// be empty.
pub fn phases(c: &Curve) -> Vec<(Phase, std::ops::Range<usize>)> {
    let n = c.dh.len();
    let f = features(c);
    let kp = c.dh.iter().position(|&x| x == f.dh_at_peak).unwrap_or(0);
    let start_peak = (0..=kp)
        .find(|&k| c.tau[k] >= 0.9 * f.peak_tau)
        .unwrap_or(kp);
    let mut end_peak = kp + 1;
    while end_peak < n && c.tau[end_peak] >= 0.9 * f.peak_tau {
        end_peak += 1;
    }
    let dh_end = c.dh[n - 1];
    let start_res = (0..n)
        .find(|&k| c.dh[k] >= 0.8 * dh_end)
        .unwrap_or(n)
        .max(end_peak);
    vec![
        (Phase::PrePeak, 0..start_peak),
        (Phase::Peak, start_peak..end_peak),
        (Phase::Softening, end_peak..start_res),
        (Phase::Residual, start_res..n),
    ]
}

/// Mean and sample standard deviation (0 for fewer than two values).
pub fn mean_std(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    if v.len() < 2 {
        return (m, 0.0);
    }
    let s = (v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (n - 1.0)).sqrt();
    (m, s)
}

/// A band: the mean curve and its standard deviation at each grid point.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Band {
    pub mean: Curve,
    pub sd_tau: Vec<f64>,
    pub sd_dv: Vec<f64>,
}

/// The band of several curves resampled on `grid`: their mean and sample standard deviation.
pub fn band(curves: &[Curve], grid: &[f64]) -> Band {
    let rs: Vec<Curve> = curves.iter().map(|c| resample(c, grid)).collect();
    let mut mean = Curve {
        dh: grid.to_vec(),
        ..Default::default()
    };
    let (mut st, mut sv) = (Vec::new(), Vec::new());
    for k in 0..grid.len() {
        let (mt, s1) = mean_std(&rs.iter().map(|c| c.tau[k]).collect::<Vec<_>>());
        let (mv, s2) = mean_std(&rs.iter().map(|c| c.dv[k]).collect::<Vec<_>>());
        mean.tau.push(mt);
        mean.dv.push(mv);
        st.push(s1);
        sv.push(s2);
    }
    Band {
        mean,
        sd_tau: st,
        sd_dv: sv,
    }
}

/// One feature, measured against simulated.
#[derive(Debug, Clone, Serialize)]
pub struct FeatureRow {
    pub name: &'static str,
    pub unit: &'static str,
    pub measured: f64,
    pub measured_sd: f64,
    pub simulated: f64,
    pub simulated_sd: f64,
    /// (simulated − measured) / √(σm² + σs²), the two σ as [`weights`] gives them (see
    /// [`compare`]).
    pub z: f64,
    pub fails: bool,
}

/// The curve error of one phase.
#[derive(Debug, Clone, Serialize)]
pub struct PhaseRow {
    pub phase: Phase,
    /// Horizontal-displacement range (m).
    pub from: f64,
    pub to: f64,
    pub rms_tau: f64,
    pub z_tau: f64,
    pub rms_dv: f64,
    pub z_dv: f64,
    pub fails: bool,
}

/// A whole comparison.
#[derive(Debug, Clone, Serialize)]
pub struct Comparison {
    pub grid: Vec<f64>,
    pub measured: Band,
    pub simulated: Band,
    pub features: Vec<FeatureRow>,
    /// The curve error over the whole grid.
    pub overall: PhaseRow,
    /// |z| above this is outside the noise ([`Weights::threshold`]).
    pub threshold: f64,
    /// Measured replicates (specimens) compared, and the degrees of freedom of `threshold`.
    pub replicates: usize,
    pub dof: usize,
    pub phases: Vec<PhaseRow>,
}

/// How a comparison of `r` measured specimens with the mean of `n` model packings weighs the two
/// spreads: the difference of the two means has the variance
/// `σ_lab²·measured² + σ_model²·model²`, `σ_lab` and `σ_model` the spreads of one specimen and of one
/// run.
/// - `r ≥ 2`: the lab's spread is estimated from its replicates (each replicate holds its specimen's
///   luck and the lab noise), so the two means are two samples: `measured = 1/√r`, `model = 1/√n`;
///   the quantile is Student's t with `min(r, n) − 1` degrees of freedom (the lower bound of
///   Welch–Satterthwaite's).
/// - `r = 1`: one specimen has no spread to estimate; its packing luck is taken to be the model's
///   (the specimen is one more draw from the packings: a prediction interval), so
///   `σ_lab = stated noise`, `measured = 1` and `model = √(1 + 1/n)`, with `n − 1` degrees of
///   freedom.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Weights {
    pub measured: f64,
    pub model: f64,
    /// Degrees of freedom of the quantile.
    pub dof: usize,
    /// The 95 % two-sided quantile of |z| (see [`z_threshold`]).
    pub threshold: f64,
}

/// [`Weights`] of `r` measured specimens against `n` packings.
pub fn weights(r: usize, n: usize) -> Weights {
    let nf = n.max(1) as f64;
    let (measured, model, smaller) = if r >= 2 {
        (1.0 / (r as f64).sqrt(), 1.0 / nf.sqrt(), r.min(n))
    } else {
        (1.0, (1.0 + 1.0 / nf).sqrt(), n)
    };
    Weights {
        measured,
        model,
        dof: smaller.saturating_sub(1),
        threshold: z_threshold(smaller),
    }
}

/// The packing luck of the difference between the mean of `r` measured specimens and the model
/// mean of `n` packings, in units of one packing's variance, when both are taken to scatter as
/// the model's packings do: `1/r + 1/n` (one specimen: one more draw, `1 + 1/n`). The diagnosis
/// whitens by it and the calibration widens its per-seed spread by its root.
pub fn packing_luck(r: usize, n: usize) -> f64 {
    1.0 / r.max(1) as f64 + 1.0 / n.max(1) as f64
}

/// How many combined standard deviations make a difference "outside the noise" when the smaller
/// sample has `n` members: the two-sided 95 % quantile of Student's t with `n − 1` degrees of
/// freedom, 1.96 for many; 2 with a single run (no spread: the measured noise alone).
pub fn z_threshold(n: usize) -> f64 {
    const T975: [(usize, f64); 14] = [
        (1, 12.71),
        (2, 4.30),
        (3, 3.18),
        (4, 2.78),
        (5, 2.57),
        (6, 2.45),
        (7, 2.36),
        (8, 2.31),
        (9, 2.26),
        (10, 2.23),
        (15, 2.13),
        (20, 2.09),
        (30, 2.04),
        (usize::MAX, 1.96),
    ];
    if n < 2 {
        return 2.0;
    }
    let df = n - 1;
    // The quantile at the largest tabulated df not above `df` (conservative in between).
    T975.iter()
        .rev()
        .find(|(d, _)| *d <= df)
        .map(|t| t.1)
        .unwrap_or(12.71)
}

/// Standard deviation of each feature of a measured curve under its stated noise, by 64
/// perturbed copies (Gaussian, seeded: the result is reproducible).
pub fn feature_noise(c: &Curve, sd_tau: f64, sd_dv: f64) -> [f64; 8] {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_pcg::Pcg64::seed_from_u64(0x5eed);
    let mut gauss = move || {
        // Box–Muller.
        let (u1, u2): (f64, f64) = (rng.gen::<f64>().max(1e-300), rng.gen());
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    };
    let mut samples: Vec<[f64; 8]> = Vec::new();
    for _ in 0..64 {
        let p = Curve {
            dh: c.dh.clone(),
            tau: c.tau.iter().map(|t| t + sd_tau * gauss()).collect(),
            dv: c.dv.iter().map(|v| v + sd_dv * gauss()).collect(),
        };
        samples.push(features(&p).values());
    }
    let mut out = [0.0; 8];
    for (j, o) in out.iter_mut().enumerate() {
        *o = mean_std(&samples.iter().map(|s| s[j]).collect::<Vec<_>>()).1;
    }
    out
}

/// Compares measured replicates (`noise` = stated σ of τ and of the vertical displacement) with
/// simulated curves over several packings. The grid spans the displacement both cover, 60 points.
///
/// The bands of the result are the standard deviations that enter the z, weighted as
/// [`weights`] says: for several replicates the uncertainty of each mean (the measured spread per
/// point the larger of the replicates' and the stated noise, so two replicates that agree by
/// chance do not make a band narrower than the instrument); for one specimen its stated noise and
/// the model band of one more run.
pub fn compare(measured: &[Curve], noise: (f64, f64), simulated: &[Curve]) -> Comparison {
    let end = measured
        .iter()
        .chain(simulated)
        .map(|c| *c.dh.last().unwrap_or(&0.0))
        .fold(f64::INFINITY, f64::min);
    let start = measured
        .iter()
        .chain(simulated)
        .map(|c| c.dh[0])
        .fold(f64::NEG_INFINITY, f64::max)
        .max(0.0);
    let npts = 60;
    let grid: Vec<f64> = (0..npts)
        .map(|k| start + (end - start) * k as f64 / (npts - 1) as f64)
        .collect();
    let r = measured.len();
    let w = weights(r, simulated.len());
    let per_specimen = |spread: f64, noise: f64| {
        if r >= 2 {
            spread.max(noise)
        } else {
            noise
        }
    };
    let mut mb = band(measured, &grid);
    for (s, v) in mb.sd_tau.iter_mut().zip(mb.sd_dv.iter_mut()) {
        *s = per_specimen(*s, noise.0) * w.measured;
        *v = per_specimen(*v, noise.1) * w.measured;
    }
    let mut sb = band(simulated, &grid);
    sb.sd_tau.iter_mut().for_each(|s| *s *= w.model);
    sb.sd_dv.iter_mut().for_each(|s| *s *= w.model);
    // Features: measured from the mean curve, its spread from the replicates and the noise.
    let fm = features(&mb.mean).values();
    let fn_ = feature_noise(&mb.mean, noise.0, noise.1);
    let rep: Vec<[f64; 8]> = measured
        .iter()
        .map(|c| features(&resample(c, &grid)).values())
        .collect();
    let sims: Vec<[f64; 8]> = simulated
        .iter()
        .map(|c| features(&resample(c, &grid)).values())
        .collect();
    let mut frows = Vec::new();
    for (j, &(name, unit)) in FEATURES.iter().enumerate() {
        let (_, rep_sd) = mean_std(&rep.iter().map(|f| f[j]).collect::<Vec<_>>());
        let msd = per_specimen(rep_sd, fn_[j]) * w.measured;
        let (sm, ssd) = mean_std(&sims.iter().map(|f| f[j]).collect::<Vec<_>>());
        let ssd = ssd * w.model;
        let comb = (msd * msd + ssd * ssd).sqrt();
        let z = if comb > 0.0 {
            (sm - fm[j]) / comb
        } else if sm == fm[j] {
            0.0
        } else {
            f64::INFINITY
        };
        frows.push(FeatureRow {
            name,
            unit,
            measured: fm[j],
            measured_sd: msd,
            simulated: sm,
            simulated_sd: ssd,
            z,
            fails: z.is_nan() || z.abs() > w.threshold,
        });
    }
    let row = |phase: Phase, r: std::ops::Range<usize>| {
        let (mut st, mut zt, mut sv, mut zv) = (0.0, 0.0, 0.0, 0.0);
        for k in r.clone() {
            let dt = sb.mean.tau[k] - mb.mean.tau[k];
            let dv = sb.mean.dv[k] - mb.mean.dv[k];
            let ct = (mb.sd_tau[k].powi(2) + sb.sd_tau[k].powi(2))
                .sqrt()
                .max(1e-300);
            let cv = (mb.sd_dv[k].powi(2) + sb.sd_dv[k].powi(2))
                .sqrt()
                .max(1e-300);
            st += dt * dt;
            sv += dv * dv;
            zt += (dt / ct).powi(2);
            zv += (dv / cv).powi(2);
        }
        let n = r.len().max(1) as f64;
        let (z_tau, z_dv) = ((zt / n).sqrt(), (zv / n).sqrt());
        let empty = r.is_empty();
        PhaseRow {
            phase,
            from: if empty { f64::NAN } else { grid[r.start] },
            to: if empty { f64::NAN } else { grid[r.end - 1] },
            rms_tau: (st / n).sqrt(),
            z_tau,
            rms_dv: (sv / n).sqrt(),
            z_dv,
            fails: !empty && (z_tau > w.threshold || z_dv > w.threshold),
        }
    };
    let mut overall = row(Phase::PrePeak, 0..grid.len());
    overall.fails = overall.z_tau > w.threshold || overall.z_dv > w.threshold;
    let phases = phases(&mb.mean)
        .into_iter()
        .map(|(p, r)| row(p, r))
        .collect();
    Comparison {
        grid,
        measured: mb,
        simulated: sb,
        features: frows,
        overall,
        threshold: w.threshold,
        replicates: r,
        dof: w.dof,
        phases,
    }
}

/// Least-squares Mohr–Coulomb envelope through `(σn, τ)`: `(c, φ in degrees)`; `None` for fewer
/// than two distinct stresses.
pub fn envelope(sigma: &[f64], tau: &[f64]) -> Option<(f64, f64)> {
    let (slope, c) = crate::analysis::fit::line(sigma, tau)?;
    Some((c, slope.atan().to_degrees()))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A curve with known features: τ rises linearly to 100 kPa at 1 mm, falls linearly to
    /// 60 kPa at 3 mm and stays; dv = −0.01 mm/mm up to 1 mm, then +0.2 mm/mm.
    fn synthetic() -> Curve {
        let dh: Vec<f64> = (0..=100).map(|k| k as f64 * 5e-5).collect();
        let tau = dh
            .iter()
            .map(|&x| {
                if x <= 1e-3 {
                    1e8 * x
                } else if x <= 3e-3 {
                    1e5 - 2e7 * (x - 1e-3)
                } else {
                    6e4
                }
            })
            .collect();
        let dv = dh
            .iter()
            .map(|&x| {
                if x <= 1e-3 {
                    -0.01 * x
                } else {
                    -1e-5 + 0.2 * (x - 1e-3)
                }
            })
            .collect();
        Curve { dh, tau, dv }
    }

    #[test]
    fn features_of_a_piecewise_linear_curve() {
        let f = features(&synthetic());
        // Exact on the grid points (1 mm is a grid point), up to float round-off.
        assert!((f.peak_tau - 1e5).abs() < 1e-6);
        assert!((f.dh_at_peak - 1e-3).abs() < 1e-15);
        assert!((f.residual_tau - 6e4).abs() < 1e-6);
        assert!((f.pre_peak_stiffness / 1e8 - 1.0).abs() < 1e-9);
        assert!((f.dilation_onset_dh - 1e-3).abs() < 1e-15);
        assert!((f.max_dilation_rate - 0.2).abs() < 1e-9);
        assert!((f.dilation_angle - 0.2f64.atan().to_degrees()).abs() < 1e-7);
        let ph = phases(&synthetic());
        // 90 % of the peak is reached at 0.9 mm (index 18) and left after 1.5 mm (index 30).
        assert_eq!(ph[0].1, 0..18);
        assert_eq!(ph[1].1, 18..31);
        assert_eq!(ph[3].1.start, 80);
    }

    #[test]
    fn a_curve_compared_with_itself_passes_and_a_shifted_one_fails() {
        let c = synthetic();
        let cmp = compare(
            std::slice::from_ref(&c),
            (1e3, 1e-6),
            &[c.clone(), c.clone()],
        );
        assert!(cmp.features.iter().all(|f| !f.fails));
        assert!(cmp.phases.iter().all(|p| !p.fails));
        // 20 % more strength everywhere: 12–20 kPa against a 1 kPa noise (z ≥ 12) fails in every
        // phase; three identical runs (no spread) give the threshold t(2 dof) = 4.30.
        let mut s = c.clone();
        s.tau.iter_mut().for_each(|t| *t *= 1.2);
        let cmp = compare(&[c], (1e3, 1e-6), &[s.clone(), s.clone(), s]);
        assert!(
            cmp.features
                .iter()
                .find(|f| f.name == "peak_tau")
                .unwrap()
                .fails
        );
        assert!(cmp.phases.iter().all(|p| p.fails));
    }

    /// Replicates are a sample of their own: the bands are the σ of each mean (replicate spread
    /// over √r, packing spread over √n), with t at min(r, n) − 1 degrees of freedom; one
    /// specimen gets its noise against the model band of one more run, t at n − 1. Constant
    /// offsets keep every σ exact on the grid (to float round-off).
    #[test]
    fn replicates_are_weighed_as_a_second_sample() {
        let c = synthetic();
        let shifted = |d: f64| {
            let mut s = c.clone();
            s.tau.iter_mut().for_each(|t| *t += d);
            s
        };
        // Sample sd of (−a, 0, a) is a; of five offsets (−2b, −b, 0, b, 2b) it is b·√2.5.
        let (a, b) = (4e3, 2e3);
        let reps: Vec<Curve> = [-a, 0.0, a].iter().map(|&d| shifted(d)).collect();
        let sims: Vec<Curve> = [-2.0, -1.0, 0.0, 1.0, 2.0]
            .iter()
            .map(|&k| shifted(1e4 + k * b))
            .collect();
        let noise = (1e3, 1e-6);
        let two = compare(&reps, noise, &sims);
        let (sm, ss) = (a / 3f64.sqrt(), b * 2.5f64.sqrt() / 5f64.sqrt());
        for k in 0..two.grid.len() {
            assert!((two.measured.sd_tau[k] / sm - 1.0).abs() < 1e-9);
            assert!((two.simulated.sd_tau[k] / ss - 1.0).abs() < 1e-9);
        }
        assert_eq!((two.threshold, two.dof), (4.30, 2));
        let peak = two.features.iter().find(|f| f.name == "peak_tau").unwrap();
        assert!((peak.z - 1e4 / (sm * sm + ss * ss).sqrt()).abs() < 1e-6 * peak.z);
        // Replicates that agree closer than the instrument are held at its noise.
        let tight: Vec<Curve> = [-1.0, 0.0, 1.0].iter().map(|&d| shifted(d)).collect();
        let t = compare(&tight, noise, &sims);
        assert!((t.measured.sd_tau[0] / (1e3 / 3f64.sqrt()) - 1.0).abs() < 1e-9);
        // One specimen.
        let one = compare(&reps[1..2], noise, &sims);
        let widened = b * 2.5f64.sqrt() * (1.2f64).sqrt();
        for k in 0..one.grid.len() {
            assert!((one.measured.sd_tau[k] / 1e3 - 1.0).abs() < 1e-12);
            assert!((one.simulated.sd_tau[k] / widened - 1.0).abs() < 1e-9);
        }
        assert_eq!((one.threshold, one.dof), (2.78, 4));
    }

    #[test]
    fn envelope_recovers_c_and_phi() {
        let s = [5e4, 1e5, 1.5e5];
        let t: Vec<f64> = s
            .iter()
            .map(|x| 1e4 + x * 30f64.to_radians().tan())
            .collect();
        let (c, phi) = envelope(&s, &t).unwrap();
        assert!((c - 1e4).abs() < 1e-6 && (phi - 30.0).abs() < 1e-9);
    }
}

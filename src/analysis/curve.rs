//! Features of a direct-shear curve, as a laboratory report gives them.
//!
//! Inputs: shear strain `γ` (lateral displacement / box diameter, increasing), shear stress `τ`,
//! volumetric strain `εv` (top-plate rise / initial height: dilation positive) and the height and
//! diameter to convert strains back to displacements.
//!
//! - **peak**: the largest `τ`, and the strain at which it occurs;
//! - **residual**: the mean `τ` over the last `residual_window` fraction of the strain range;
//! - **dilation angle** `ψ = atan(max dδv/dδh)`: the steepest rise of the top plate against the
//!   lateral displacement, from a least-squares slope over a sliding window of
//!   `slope_window` (fraction of the range) — a raw point-to-point derivative is dominated by
//!   noise; negative when the specimen only contracts;
//! - **friction angle** from one test: `atan(τ_peak/σn)` (the secant angle at the origin, with
//!   no cohesion) — over several normal stresses the envelope fit is better.

use super::fit;

/// Features of one curve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Features {
    pub peak_tau: f64,
    pub strain_at_peak: f64,
    pub residual_tau: f64,
    pub max_dilation_rate: f64,
    pub dilation_angle_deg: f64,
    pub final_volumetric_strain: f64,
}

/// Computes the [`Features`]; NaN fields when the curve is too short.
pub fn features(
    strain: &[f64],
    tau: &[f64],
    ev: &[f64],
    height: f64,
    diameter: f64,
    residual_window: f64,
    slope_window: f64,
) -> Features {
    let n = strain.len().min(tau.len()).min(ev.len());
    let nan = Features {
        peak_tau: f64::NAN,
        strain_at_peak: f64::NAN,
        residual_tau: f64::NAN,
        max_dilation_rate: f64::NAN,
        dilation_angle_deg: f64::NAN,
        final_volumetric_strain: f64::NAN,
    };
    if n < 3 {
        return nan;
    }
    let (mut kp, mut tp) = (0, f64::NEG_INFINITY);
    for (k, &t) in tau[..n].iter().enumerate() {
        if t > tp {
            tp = t;
            kp = k;
        }
    }
    let (g0, g1) = (strain[0], strain[n - 1]);
    let span = g1 - g0;
    let cut = g1 - residual_window * span;
    let tail: Vec<f64> = (0..n)
        .filter(|&k| strain[k] >= cut)
        .map(|k| tau[k])
        .collect();
    let residual = tail.iter().sum::<f64>() / tail.len().max(1) as f64;
    // δh = γ·D, δv = εv·H.
    let w = slope_window * span;
    let mut best = f64::NEG_INFINITY;
    let mut start = 0;
    for end in 0..n {
        while strain[end] - strain[start] > w {
            start += 1;
        }
        if end - start < 2 {
            continue;
        }
        let xs: Vec<f64> = (start..=end).map(|k| strain[k] * diameter).collect();
        let ys: Vec<f64> = (start..=end).map(|k| ev[k] * height).collect();
        if let Some((slope, _)) = fit::line(&xs, &ys) {
            best = best.max(slope);
        }
    }
    let rate = if best.is_finite() { best } else { f64::NAN };
    Features {
        peak_tau: tp,
        strain_at_peak: strain[kp],
        residual_tau: residual,
        max_dilation_rate: rate,
        dilation_angle_deg: rate.atan().to_degrees(),
        final_volumetric_strain: ev[n - 1],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn synthetic_curve() {
        // τ rises linearly to 60 at γ = 0.05, then falls to 50; εv = 0 then rises with slope
        // dδv/dδh = 0.2 (ψ = 11.31°).
        let (h, d) = (0.02, 0.07);
        let g: Vec<f64> = (0..=200).map(|k| k as f64 * 0.001).collect();
        let tau: Vec<f64> = g
            .iter()
            .map(|&x| {
                if x < 0.05 {
                    1200.0 * x
                } else {
                    (60.0 - 200.0 * (x - 0.05)).max(50.0)
                }
            })
            .collect();
        let ev: Vec<f64> = g
            .iter()
            .map(|&x| {
                if x < 0.05 {
                    0.0
                } else {
                    0.2 * (x - 0.05) * d / h
                }
            })
            .collect();
        let f = features(&g, &tau, &ev, h, d, 0.2, 0.1);
        assert!((f.peak_tau - 60.0).abs() < 1e-9);
        assert!((f.strain_at_peak - 0.05).abs() < 1e-12);
        assert!((f.residual_tau - 50.0).abs() < 1e-9);
        assert!((f.dilation_angle_deg - 0.2f64.atan().to_degrees()).abs() < 1e-6);
    }
}

//! Least-squares straight line, shared by the calibration tests (stiffness of a pull, slope of a
//! heap) and the convergence checks.

/// Slope and intercept of the least-squares line `y = a·x + b`; `None` with fewer than two
/// points or all `x` equal.
pub fn line(xs: &[f64], ys: &[f64]) -> Option<(f64, f64)> {
    let n = xs.len().min(ys.len());
    if n < 2 {
        return None;
    }
    let (xs, ys) = (&xs[..n], &ys[..n]);
    let mx = xs.iter().sum::<f64>() / n as f64;
    let my = ys.iter().sum::<f64>() / n as f64;
    let sxx = xs.iter().map(|x| (x - mx).powi(2)).sum::<f64>();
    if sxx == 0.0 {
        return None;
    }
    let sxy = xs
        .iter()
        .zip(ys)
        .map(|(x, y)| (x - mx) * (y - my))
        .sum::<f64>();
    let slope = sxy / sxx;
    Some((slope, my - slope * mx))
}

#[cfg(test)]
mod tests {
    #[test]
    fn exact_line_and_degenerate_input() {
        let (a, b) = super::line(&[0.0, 1.0, 2.0], &[1.0, 3.0, 5.0]).unwrap();
        assert!((a - 2.0).abs() < 1e-15 && (b - 1.0).abs() < 1e-15);
        assert!(super::line(&[1.0], &[1.0]).is_none());
        assert!(super::line(&[1.0, 1.0], &[1.0, 2.0]).is_none());
    }
}

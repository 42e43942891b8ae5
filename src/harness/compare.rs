//! Comparison of histories and the summary tables.
//!
//! **Relative difference.** For a quantity `q` recorded at the steps both histories share, with
//! `r_k` the reference history and `o_k` ours, and `S = max_k |r_k|` the largest magnitude the
//! reference reaches:
//!
//! ```text
//! max rel = max_k |o_k − r_k| / S,     RMS rel = √(mean_k (o_k − r_k)²) / S.
//! ```
//!
//! Dividing by the reference's maximum rather than point by point keeps zero crossings (a
//! tangential force reversing, a velocity through zero) from producing meaningless ratios. When the
//! reference is identically zero the difference is reported as 0 if ours is zero too, else ∞.
//! A NaN anywhere fails the quantity.
//!
//! Ensembles ([`super::cases::Kind::Ensemble`]): per seed, the mean of each quantity over the last
//! `window` of the run; `max rel` is `|⟨o⟩ − ⟨r⟩| / |⟨r⟩|` of the ensemble means, `RMS rel` the
//! RMS over that window of the difference of the ensemble-mean histories over `|⟨r⟩|`, and the
//! tolerance is `max(check tolerance, spread)` with spread the largest range (max − min over the
//! seeds) of either code over `|⟨r⟩|`.
//!
//! Curves ([`super::cases::Kind::Curves`]): the same over the whole history, bin by bin: each
//! run's rows after step 0 are averaged in `bins` equal step intervals; with `⟨·⟩_b` the ensemble
//! mean of bin `b` and `S = max_b |⟨r⟩_b|`, `max rel = max_b |⟨o⟩_b − ⟨r⟩_b| / S`, `RMS rel` the
//! RMS over the bins, and the tolerance `max(check tolerance, max_b range_b / S)`, `range_b` the
//! larger of the two codes' max − min over the seeds in bin `b`.

use super::cases::{Case, Check, Code, Kind};
use super::history::History;

/// One row of a summary table.
#[derive(Debug, Clone)]
pub struct Row {
    pub quantity: String,
    pub code: Code,
    pub max_rel: f64,
    pub rms_rel: f64,
    pub tolerance: f64,
    pub pass: bool,
    /// Steps compared.
    pub compared: usize,
    pub note: String,
}

/// The reference must reach our last recorded step, or stop less than one of its own recording
/// intervals before it (LIGGGHTS prints only every k-th step, we also record the last): a
/// truncated run is not compared over its prefix.
pub fn covers(ours: &History, reference: &History) -> Result<(), String> {
    let (r_last, o_last) = (
        reference.steps.last().copied().unwrap_or(0),
        ours.steps.last().copied().unwrap_or(0),
    );
    let spacing = match reference.steps.as_slice() {
        [.., a, b] => b - a,
        _ => 1,
    };
    if r_last > o_last || o_last - r_last >= spacing.max(1) {
        return Err(format!(
            "the reference ends at step {r_last}, ours at step {o_last}: truncated or from another run length"
        ));
    }
    Ok(())
}

/// `max rel` and `RMS rel` of `ours` against `reference` for `column` (module docs), over the
/// steps both have; `Err` names what is missing.
pub fn metric(
    ours: &History,
    reference: &History,
    column: &str,
) -> Result<(f64, f64, usize), String> {
    let ci_o = ours
        .index(column)
        .ok_or_else(|| format!("our history has no column '{column}'"))?;
    let ci_r = reference
        .index(column)
        .ok_or_else(|| format!("the reference has no column '{column}'"))?;
    covers(ours, reference)?;
    let mut pairs = Vec::with_capacity(reference.len());
    for (k, step) in reference.steps.iter().enumerate() {
        if let Ok(j) = ours.steps.binary_search(step) {
            pairs.push((ours.rows[j][ci_o], reference.rows[k][ci_r]));
        }
    }
    if pairs.is_empty() {
        return Err("no step in common".into());
    }
    if pairs.iter().any(|(o, r)| o.is_nan() || r.is_nan()) {
        return Ok((f64::NAN, f64::NAN, pairs.len()));
    }
    let scale = pairs.iter().map(|p| p.1.abs()).fold(0.0, f64::max);
    let dmax = pairs.iter().map(|(o, r)| (o - r).abs()).fold(0.0, f64::max);
    let dsq = pairs.iter().map(|(o, r)| (o - r) * (o - r)).sum::<f64>() / pairs.len() as f64;
    if scale == 0.0 {
        let v = if dmax == 0.0 { 0.0 } else { f64::INFINITY };
        return Ok((v, v, pairs.len()));
    }
    Ok((dmax / scale, dsq.sqrt() / scale, pairs.len()))
}

/// A row for `check` of a deterministic case.
pub fn deterministic_row(ours: &History, reference: &History, code: Code, check: &Check) -> Row {
    match metric(ours, reference, check.column) {
        Ok((max_rel, rms_rel, n)) => Row {
            quantity: check.column.to_string(),
            code,
            max_rel,
            rms_rel,
            tolerance: check.tolerance,
            pass: max_rel <= check.tolerance,
            compared: n,
            note: check.note.to_string(),
        },
        Err(e) => Row {
            quantity: check.column.to_string(),
            code,
            max_rel: f64::NAN,
            rms_rel: f64::NAN,
            tolerance: check.tolerance,
            pass: false,
            compared: 0,
            note: e,
        },
    }
}

/// Mean of `column` over the rows with `time ≥ (1 − window)·t_last`.
fn window_mean(h: &History, column: &str, window: f64) -> Option<f64> {
    let c = h.index(column)?;
    let t_end = *h.time.last()?;
    let t0 = (1.0 - window) * t_end;
    let vals: Vec<f64> = h
        .time
        .iter()
        .zip(&h.rows)
        .filter(|(t, _)| **t >= t0)
        .map(|(_, r)| r[c])
        .collect();
    (!vals.is_empty()).then(|| vals.iter().sum::<f64>() / vals.len() as f64)
}

/// Ensemble mean history of `column` over the runs, at the steps of the first run all share.
fn mean_history(runs: &[History], column: &str) -> Option<(Vec<u64>, Vec<f64>, Vec<f64>)> {
    let first = runs.first()?;
    let cols: Vec<usize> = runs
        .iter()
        .map(|h| h.index(column))
        .collect::<Option<_>>()?;
    let mut steps = Vec::new();
    let mut time = Vec::new();
    let mut mean = Vec::new();
    'rows: for (k, s) in first.steps.iter().enumerate() {
        let mut sum = 0.0;
        for (h, &c) in runs.iter().zip(&cols) {
            match h.steps.binary_search(s) {
                Ok(j) => sum += h.rows[j][c],
                Err(_) => continue 'rows,
            }
        }
        steps.push(*s);
        time.push(first.time[k]);
        mean.push(sum / runs.len() as f64);
    }
    Some((steps, time, mean))
}

/// Summary statistics of one quantity of an ensemble comparison.
#[derive(Debug, Clone)]
pub struct EnsembleStat {
    pub mean_ours: f64,
    pub mean_ref: f64,
    pub range_ours: f64,
    pub range_ref: f64,
}

/// A row for `check` of an ensemble case, from one history per seed of each code.
pub fn ensemble_row(
    ours: &[History],
    reference: &[History],
    code: Code,
    check: &Check,
    window: f64,
) -> (Row, Option<EnsembleStat>) {
    let fail = |msg: String| {
        (
            Row {
                quantity: check.column.to_string(),
                code,
                max_rel: f64::NAN,
                rms_rel: f64::NAN,
                tolerance: check.tolerance,
                pass: false,
                compared: 0,
                note: msg,
            },
            None,
        )
    };
    let means = |runs: &[History]| -> Option<Vec<f64>> {
        runs.iter()
            .map(|h| window_mean(h, check.column, window))
            .collect()
    };
    let (Some(mo), Some(mr)) = (means(ours), means(reference)) else {
        return fail(format!("column '{}' missing in a run", check.column));
    };
    if mo.is_empty() || mr.is_empty() {
        return fail("no runs".into());
    }
    let avg = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let range = |v: &[f64]| {
        v.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
            - v.iter().cloned().fold(f64::INFINITY, f64::min)
    };
    let st = EnsembleStat {
        mean_ours: avg(&mo),
        mean_ref: avg(&mr),
        range_ours: range(&mo),
        range_ref: range(&mr),
    };
    let scale = st.mean_ref.abs();
    if scale.is_nan() || scale <= 0.0 {
        return fail(format!(
            "reference mean of '{}' is {}",
            check.column, st.mean_ref
        ));
    }
    let max_rel = (st.mean_ours - st.mean_ref).abs() / scale;
    let spread = st.range_ours.max(st.range_ref) / scale;
    // RMS over the window of the difference of the ensemble-mean histories.
    let rms_rel = match (
        mean_history(ours, check.column),
        mean_history(reference, check.column),
    ) {
        (Some((so, to, vo)), Some((sr, _, vr))) => {
            let t0 = (1.0 - window) * to.last().copied().unwrap_or(0.0);
            let mut acc = 0.0;
            let mut n = 0usize;
            for ((s, t), x) in so.iter().zip(&to).zip(&vo) {
                if *t < t0 {
                    continue;
                }
                if let Ok(j) = sr.binary_search(s) {
                    acc += (x - vr[j]).powi(2);
                    n += 1;
                }
            }
            if n > 0 {
                (acc / n as f64).sqrt() / scale
            } else {
                f64::NAN
            }
        }
        _ => f64::NAN,
    };
    let tolerance = check.tolerance.max(spread);
    let note = format!(
        "{}; ours {:.4e} (range {:.2e}), {} {:.4e} (range {:.2e}), {} seeds",
        check.note,
        st.mean_ours,
        st.range_ours,
        code.name(),
        st.mean_ref,
        st.range_ref,
        mo.len().min(mr.len())
    );
    (
        Row {
            quantity: check.column.to_string(),
            code,
            max_rel,
            rms_rel,
            tolerance,
            pass: max_rel <= tolerance,
            compared: mo.len().min(mr.len()),
            note,
        },
        Some(st),
    )
}

/// Means of `column` of `h` in `bins` equal step intervals `(b·L/n, (b+1)·L/n]`, `L` the last
/// step (step 0, the start, is left out); `None` when the column is missing or a bin is empty.
fn bin_means(h: &History, column: &str, bins: usize) -> Option<Vec<f64>> {
    let c = h.index(column)?;
    let last = *h.steps.last()? as f64;
    let mut sum = vec![0.0; bins];
    let mut n = vec![0usize; bins];
    for (s, r) in h.steps.iter().zip(&h.rows) {
        if *s == 0 {
            continue;
        }
        let b = (((*s as f64 / last) * bins as f64).ceil() as usize).clamp(1, bins) - 1;
        sum[b] += r[c];
        n[b] += 1;
    }
    n.iter()
        .zip(&sum)
        .map(|(&k, &x)| (k > 0).then(|| x / k as f64))
        .collect()
}

/// A row for `check` of a curves case (module docs), from one history per seed of each code.
pub fn curves_row(
    ours: &[History],
    reference: &[History],
    code: Code,
    check: &Check,
    bins: usize,
) -> Row {
    let fail = |msg: String| Row {
        quantity: check.column.to_string(),
        code,
        max_rel: f64::NAN,
        rms_rel: f64::NAN,
        tolerance: check.tolerance,
        pass: false,
        compared: 0,
        note: msg,
    };
    let per_seed = |runs: &[History]| -> Option<Vec<Vec<f64>>> {
        runs.iter()
            .map(|h| bin_means(h, check.column, bins))
            .collect()
    };
    let (Some(bo), Some(br)) = (per_seed(ours), per_seed(reference)) else {
        return fail(format!(
            "column '{}' missing or a bin empty in a run",
            check.column
        ));
    };
    if bo.is_empty() || br.is_empty() || bins == 0 {
        return fail("no runs".into());
    }
    let stats = |runs: &[Vec<f64>], b: usize| {
        let v: Vec<f64> = runs.iter().map(|r| r[b]).collect();
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        let hi = v.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        let lo = v.iter().cloned().fold(f64::INFINITY, f64::min);
        (mean, hi - lo)
    };
    let so: Vec<(f64, f64)> = (0..bins).map(|b| stats(&bo, b)).collect();
    let sr: Vec<(f64, f64)> = (0..bins).map(|b| stats(&br, b)).collect();
    let scale = sr.iter().map(|x| x.0.abs()).fold(0.0, f64::max);
    if scale.is_nan() || scale <= 0.0 || so.iter().any(|x| x.0.is_nan()) {
        return fail(format!(
            "reference curve of '{}' has scale {scale}",
            check.column
        ));
    }
    let diff: Vec<f64> = so
        .iter()
        .zip(&sr)
        .map(|(o, r)| (o.0 - r.0).abs() / scale)
        .collect();
    let (worst, max_rel) = diff
        .iter()
        .cloned()
        .enumerate()
        .fold((0, 0.0), |a, (b, d)| if d > a.1 { (b, d) } else { a });
    let rms_rel = (diff.iter().map(|d| d * d).sum::<f64>() / bins as f64).sqrt();
    let spread = so
        .iter()
        .zip(&sr)
        .map(|(o, r)| o.1.max(r.1))
        .fold(0.0, f64::max)
        / scale;
    let tolerance = check.tolerance.max(spread);
    let note = format!(
        "{}; {} bins, scale {:.4e}; largest difference in bin {}/{}: ours {:.4e}, {} {:.4e}; spread {:.2e}; {} seeds",
        check.note,
        bins,
        scale,
        worst + 1,
        bins,
        so[worst].0,
        code.name(),
        sr[worst].0,
        spread,
        bo.len().min(br.len())
    );
    Row {
        quantity: check.column.to_string(),
        code,
        max_rel,
        rms_rel,
        tolerance,
        pass: max_rel <= tolerance,
        compared: bins,
        note,
    }
}

/// Rows of `case` against one code: `ours[i]`, `reference[i]` for the i-th seed.
pub fn case_rows(case: &Case, code: Code, ours: &[History], reference: &[History]) -> Vec<Row> {
    let Some(r) = case.reference(code) else {
        return Vec::new();
    };
    match &case.kind {
        Kind::Deterministic => r
            .checks
            .iter()
            .map(|c| deterministic_row(&ours[0], &reference[0], code, c))
            .collect(),
        Kind::Ensemble { window, .. } => r
            .checks
            .iter()
            .map(|c| ensemble_row(ours, reference, code, c, *window).0)
            .collect(),
        Kind::Curves { bins, .. } => r
            .checks
            .iter()
            .map(|c| curves_row(ours, reference, code, c, *bins))
            .collect(),
    }
}

/// `x` with three significant digits (`1.23e-7`), or `-` for NaN.
pub fn sci(x: f64) -> String {
    if x.is_nan() {
        "NaN".into()
    } else if x.is_infinite() {
        "inf".into()
    } else if x == 0.0 {
        "0".into()
    } else {
        format!("{x:.2e}")
    }
}

/// `x` rounded for a snapshot, stable across machines: below 1e-6 (round-off, exact or amplified
/// by impacts: far inside every deterministic tolerance, and its digits depend on the machine)
/// `<1e-6`, else two significant digits.
pub fn rounded(x: f64) -> String {
    if x.is_nan() || x.is_infinite() {
        sci(x)
    } else if x.abs() < 1e-6 {
        "<1e-6".into()
    } else {
        format!("{x:.1e}")
    }
}

/// A tolerance through `fmt`, unless `fmt` would hide it (`rounded` prints values below 1e-6 as
/// `<1e-6`; a tolerance is a stated constant or a spread of committed data, the same on every
/// machine, so it is shown as it is).
fn tolerance_text(fmt: fn(f64) -> String, tol: f64) -> String {
    let s = fmt(tol);
    if s.starts_with('<') {
        format!("{tol:.1e}")
    } else {
        s
    }
}

/// A fixed-width text table: `quantity | vs | max rel | RMS rel | tol | result | note`, numbers
/// through `fmt`.
pub fn table(rows: &[Row], fmt: fn(f64) -> String, with_notes: bool) -> String {
    let head = [
        "quantity",
        "vs",
        "max rel",
        "RMS rel",
        "tolerance",
        "result",
    ];
    let cells: Vec<[String; 6]> = rows
        .iter()
        .map(|r| {
            [
                r.quantity.clone(),
                r.code.name().to_string(),
                fmt(r.max_rel),
                fmt(r.rms_rel),
                tolerance_text(fmt, r.tolerance),
                if r.pass { "pass" } else { "FAIL" }.to_string(),
            ]
        })
        .collect();
    let mut w = head.map(str::len);
    for c in &cells {
        for (k, s) in c.iter().enumerate() {
            w[k] = w[k].max(s.chars().count());
        }
    }
    let line = |c: &[String]| -> String {
        let mut s = String::new();
        for (k, x) in c.iter().enumerate() {
            let pad = w[k] - x.chars().count();
            s.push_str(x);
            s.push_str(&" ".repeat(pad + 2));
        }
        s.trim_end().to_string()
    };
    let mut out = line(&head.map(str::to_string));
    out.push('\n');
    for (c, r) in cells.iter().zip(rows) {
        let mut l = line(c);
        if with_notes && !r.note.is_empty() {
            l.push_str("  ");
            l.push_str(&r.note);
        }
        out.push_str(&l);
        out.push('\n');
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn h(vals: &[f64]) -> History {
        let mut h = History::new(vec!["q".into()]);
        for (k, v) in vals.iter().enumerate() {
            h.push(k as u64, k as f64, vec![*v]);
        }
        h
    }

    #[test]
    fn relative_to_the_reference_maximum() {
        let (m, r, n) = metric(&h(&[0.0, 1.0, -2.0]), &h(&[0.0, 1.0, -4.0]), "q").unwrap();
        assert_eq!(n, 3);
        assert!((m - 0.5).abs() < 1e-15);
        assert!((r - (4.0f64 / 3.0).sqrt() / 4.0).abs() < 1e-15);
        let (m, _, _) = metric(&h(&[0.0, 0.0]), &h(&[0.0, 0.0]), "q").unwrap();
        assert_eq!(m, 0.0);
        assert!(metric(&h(&[1.0]), &h(&[1.0]), "missing").is_err());
        let (m, _, _) = metric(&h(&[f64::NAN]), &h(&[1.0]), "q").unwrap();
        assert!(m.is_nan());
        // A reference that stops early is not compared over its prefix only.
        let e = metric(&h(&[0.0, 1.0, 2.0]), &h(&[0.0, 1.0]), "q").unwrap_err();
        assert!(e.contains("ends at step 1, ours at step 2"), "{e}");
    }

    /// A run of `n` rows after step 0 whose column `q` is `f(step)`.
    fn run(n: u64, f: impl Fn(u64) -> f64) -> History {
        let mut h = History::new(vec!["q".into()]);
        for k in 0..=n {
            h.push(k, k as f64, vec![f(k)]);
        }
        h
    }

    #[test]
    fn curves_compare_bin_means_against_the_seed_spread() {
        let check = Check {
            column: "q",
            tolerance: 0.01,
            note: "test",
        };
        // Reference seeds 2t/n ± 0.1 (range 0.2 in every bin), ours 2t/n + 0.05: the last bin's
        // mean is 1.95 over (1.9, 2.0], so S = 1.95 and the largest bin difference is 0.05/S.
        let n = 100;
        let r: Vec<History> = [-0.1, 0.1]
            .iter()
            .map(|&o| run(n, move |k| 2.0 * k as f64 / n as f64 + o))
            .collect();
        let o = vec![run(n, |k| 2.0 * k as f64 / n as f64 + 0.05)];
        let row = curves_row(&o, &r, Code::Yade, &check, 10);
        let s = 2.0 * (91.0 + 100.0) / 2.0 / 100.0;
        assert!((row.max_rel - 0.05 / s).abs() < 1e-12, "{row:?}");
        assert!((row.rms_rel - 0.05 / s).abs() < 1e-12, "{row:?}");
        assert!((row.tolerance - 0.2 / s).abs() < 1e-12, "{row:?}");
        assert!(row.pass);
        // Shifted by 0.3, beyond the spread: fails; without the spread the floor decides.
        let o = vec![run(n, |k| 2.0 * k as f64 / n as f64 + 0.3)];
        assert!(!curves_row(&o, &r, Code::Yade, &check, 10).pass);
        let same = vec![run(n, |k| 2.0 * k as f64 / n as f64)];
        let row = curves_row(&o, &same, Code::Yade, &check, 10);
        assert!(!row.pass && row.tolerance == 0.01, "{row:?}");
        // Step 0 is left out of the bins; a missing column is an error row, not a pass.
        let spike = vec![run(n, |k| if k == 0 { 1e9 } else { 1.0 })];
        let ones = vec![run(n, |_| 1.0)];
        assert_eq!(
            curves_row(&spike, &ones, Code::Yade, &check, 10).max_rel,
            0.0
        );
        let missing = Check {
            column: "none",
            ..check
        };
        assert!(!curves_row(&ones, &ones, Code::Yade, &missing, 10).pass);
    }

    #[test]
    fn rounding_for_snapshots() {
        assert_eq!(rounded(3.2e-15), "<1e-6");
        assert_eq!(rounded(0.0), "<1e-6");
        assert_eq!(rounded(1.234e-7), "<1e-6");
        assert_eq!(rounded(2.345e-3), "2.3e-3");
    }
}

//! `diagnose` and `calibrate` at micro scale (`scenarios/shear_micro.toml`, ~7–12 s per run):
//! three hidden effects and a null case, each a synthetic measurement on packing seed 11, which
//! the model's seeds 1–3 do not use (an honest measurement: another specimen). All four share the
//! same model runs (baseline, re-tunable parameters, candidates on seeds 1–3) through one scratch
//! cache and one diagnosis per measurement, computed once (OnceLock).
//!
//! Hidden values are strong because the micro packing spread is large (peak τ ±10–30 kPa between
//! seeds): rolling resistance μr = 0.15, cohesion 150 kPa, fibre bond radius ×3 (the top of its
//! range).

use sandrubber::analysis::diagnose::TWIN_COS;
use sandrubber::io::measurement::{self, Measurement, Noise};
use sandrubber::physics::effects::{self, parameters::PARAMETERS, Effect};
use sandrubber::scenario::shear::{calibrate as cal, config, diagnose as dgn, lab};
use std::path::PathBuf;
use std::sync::OnceLock;

const SEEDS: [u64; 3] = [1, 2, 3];
const MEASURED_SEED: u64 = 11;

/// (hidden effect, hidden value, probe value, calibration interval)
const CASES: [(&str, f64, f64, (f64, f64)); 3] = [
    ("rolling_resistance", 0.15, 0.2, (0.03, 0.4)),
    ("cohesion", 1.5e5, 1e5, (2e4, 4e5)),
    ("fibre_bending", 3.0, 2.0, (1.0, 3.0)),
];

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn tmp() -> PathBuf {
    std::env::temp_dir().join(format!("sandrubber-diagnose-{}", std::process::id()))
}

fn model() -> config::ShearConfig {
    config::load(&root().join("scenarios/shear_micro.toml")).unwrap()
}

fn effect(name: &str) -> &'static Effect {
    effects::builtin()
        .iter()
        .copied()
        .find(|e| e.name == name)
        .unwrap()
}

fn log(s: &str) {
    eprintln!("{s}");
}

struct Shared {
    /// Per case (the three hidden, then the null): the measurement and its diagnosis.
    cases: Vec<(Measurement, dgn::Outcome)>,
}

fn plan(m: &config::ShearConfig) -> dgn::Plan<'_> {
    static BASE: OnceLock<PathBuf> = OnceLock::new();
    static CACHE: OnceLock<PathBuf> = OnceLock::new();
    let base = BASE.get_or_init(|| root().join("scenarios"));
    let cache = CACHE.get_or_init(|| tmp().join("cache"));
    dgn::Plan {
        model: m,
        registry: effects::builtin(),
        candidates: CASES.iter().map(|c| (effect(c.0), c.2)).collect(),
        tune: PARAMETERS.to_vec(),
        seeds: SEEDS.to_vec(),
        base,
        cache: Some(cache),
        log: &log,
    }
}

fn model_static() -> &'static config::ShearConfig {
    static M: OnceLock<config::ShearConfig> = OnceLock::new();
    M.get_or_init(model)
}

fn shared() -> &'static Shared {
    static S: OnceLock<Shared> = OnceLock::new();
    S.get_or_init(|| {
        let t0 = std::time::Instant::now();
        let m = model_static();
        let p = plan(m);
        // Noise: 1 kPa on τ and 2 µm on the vertical displacement, a good lab's resolution.
        let noise = Noise {
            shear_stress: 1e3,
            vertical_displacement: 2e-6,
            force: 0.0,
        };
        let hidden: Vec<Option<(&str, f64)>> = CASES
            .iter()
            .map(|c| Some((c.0, c.1)))
            .chain(std::iter::once(None))
            .collect();
        let cases = hidden
            .iter()
            .enumerate()
            .map(|(k, h)| {
                let dir = tmp().join(format!("meas-{k}"));
                let _ = std::fs::remove_dir_all(&dir);
                std::fs::create_dir_all(&dir).unwrap();
                let manifest = lab::synth(
                    m,
                    effects::builtin(),
                    *h,
                    noise,
                    MEASURED_SEED,
                    p.base,
                    p.cache,
                    &dir,
                    &mut |_, _| {},
                )
                .unwrap();
                let meas = measurement::load(&manifest).unwrap();
                let out = dgn::diagnose(std::slice::from_ref(&meas), &p).unwrap();
                let d = &out.diagnosis;
                eprintln!(
                    "case {h:?}: χ² {:.2}, absorbed {:.0} %, model-form {:.2} (quantile {:.2}); {}",
                    d.chi2_total,
                    100.0 * d.absorbed_share,
                    d.chi2_model_form,
                    d.threshold,
                    d.verdict()
                );
                for c in &d.candidates {
                    eprintln!(
                        "   {:<20} share {:.3} ± {:.3}  P(first) {:.2}  amplitude {:.3} ± {:.3}",
                        c.name, c.share, c.share_sd, c.p_first, c.amplitude, c.amplitude_sd
                    );
                }
                (meas, out)
            })
            .collect();
        eprintln!("shared diagnosis runs: {:.0} s", t0.elapsed().as_secs_f64());
        Shared { cases }
    })
}

/// The hidden effect is ranked first, or flagged as the twin of the first — and then the two
/// responses really are collinear.
fn ranked_first(k: usize) {
    let (_, out) = &shared().cases[k];
    let d = &out.diagnosis;
    let name = CASES[k].0;
    assert!(!d.nothing_missing, "{name}: {}", d.verdict());
    let top = &d.candidates[0].name;
    if top != name {
        let twin = d
            .twins
            .iter()
            .find(|t| (t.a == *top && t.b == name) || (t.b == *top && t.a == name));
        let t =
            twin.unwrap_or_else(|| panic!("{name} hidden, {top} ranked first: {}", d.verdict()));
        assert!(t.cos.abs() >= TWIN_COS);
    }
}

/// `calibrate --add` the hidden effect: the curve error (mean squared whitened misfit, the
/// objective) falls by ≥ 80 %, and the recovered value lies within its stated 95 % interval of
/// the hidden one.
fn calibrates(k: usize) {
    let (meas, _) = &shared().cases[k];
    let (name, hidden, _, bracket) = CASES[k];
    let m = model_static();
    let p = plan(m);
    let plan = cal::CalPlan {
        model: m,
        registry: effects::builtin(),
        params: vec![(effect(name), bracket)],
        seeds: SEEDS.to_vec(),
        base: p.base,
        cache: p.cache,
        // Brent to 1 % of the interval: 6 iterations were enough in trials (the error surface
        // is smooth and unimodal in one parameter).
        max_iters: 6,
        log: &log,
    };
    let c = cal::calibrate(std::slice::from_ref(meas), &plan).unwrap();
    let dir = tmp().join(format!("cal-{k}"));
    std::fs::create_dir_all(&dir).unwrap();
    let text = std::fs::read_to_string(root().join("scenarios/shear_micro.toml")).unwrap();
    let summary = cal::write_outputs(&dir, &text, &m.name, &c).unwrap();
    eprintln!("{name} hidden {hidden:e}: {summary}");
    for f in [
        "calibrate_history.csv",
        "calibrate_history.png",
        "calibrate_overlay.png",
        "calibrated.toml",
    ] {
        assert!(dir.join(f).is_file(), "{f} missing");
    }
    // The calibrated run file reads back with the effect at the fitted value.
    let back = config::load(&dir.join("calibrated.toml")).unwrap();
    let a = back.active.iter().find(|a| a.effect.name == name).unwrap();
    assert!((a.value - c.values[0]).abs() <= 1e-12 * c.values[0].abs());
    let drop = 1.0 - c.error_after / c.error_before;
    assert!(
        drop >= 0.8,
        "{name}: curve error fell by {:.0} % only",
        100.0 * drop
    );
    let off = (c.values[0] - hidden).abs();
    assert!(
        off <= c.ci95[0],
        "{name}: recovered {:e}, hidden {hidden:e}, stated 95 % interval ±{:e}",
        c.values[0],
        c.ci95[0]
    );
}

#[test]
fn rolling_resistance_is_found_and_calibrated() {
    ranked_first(0);
    calibrates(0);
}

#[test]
fn cohesion_is_found_and_calibrated() {
    ranked_first(1);
    calibrates(1);
}

#[test]
fn fibre_bending_is_found_and_calibrated() {
    ranked_first(2);
    calibrates(2);
}

#[test]
fn the_null_case_is_nothing_missing() {
    let (_, out) = &shared().cases[3];
    let d = &out.diagnosis;
    assert!(d.nothing_missing, "{}", d.verdict());
    assert!(d.verdict().starts_with("nothing missing"));
}

//! A hidden effect made by YADE rather than by us (`reference/mini_shear_rolling/`, made by
//! `sandrubber yade-measurement`): case 9's mini direct shear run by YADE from our specimens with
//! rolling resistance μr = 0.3 on every sand contact. Read as a lab measurement of our model
//! without rolling resistance (`scenarios/shear_case9.toml`, the case's own recipe and laws), the
//! comparison must fail in the direction rolling resistance explains — the model's peak and
//! residual τ and its dilation below the measured — and the same model with
//! `rolling_resistance = 0.3` must lie within the noise. The YADE run with μr = 0
//! (`without_rolling/`) is the null case: the model without the effect lies within its noise.
//!
//! Three model packings (the seeds YADE's specimens came from: the same packings in two codes);
//! six model runs, cached in Cargo's test scratch folder by `lab::simulate` (a changed model
//! or program version is a different key).

use sandrubber::analysis::lab::Comparison;
use sandrubber::scenario::shear::{config, lab};
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The μr of the committed measurement (its provenance.json).
const MU_R: f64 = 0.3;
const SEEDS: [u64; 3] = [1, 2, 3];

fn compare(manifest: &str, rolling: Option<f64>) -> (Comparison, String) {
    let m = sandrubber::io::measurement::load(&root().join(manifest))
        .unwrap_or_else(|e| panic!("{manifest}: {e}"));
    let model_file = root().join("scenarios/shear_case9.toml");
    let mut model = config::load(&model_file).unwrap_or_else(|e| panic!("{e}"));
    if let Some(mu) = rolling {
        model
            .set_effect(
                sandrubber::physics::effects::builtin(),
                "rolling_resistance",
                mu,
            )
            .unwrap();
    }
    let base = model_file.parent().unwrap();
    let cache = Path::new(env!("CARGO_TARGET_TMPDIR")).join("yade-measurement-cache");
    let t0 = std::time::Instant::now();
    let r = lab::compare(&m, &model, &SEEDS, base, Some(&cache), &mut |_, _| {})
        .unwrap_or_else(|e| panic!("compare {manifest}: {e}"));
    let out = std::env::temp_dir().join(format!(
        "sandrubber-yade-measurement-{}-{}",
        std::process::id(),
        rolling.is_some()
    ));
    std::fs::create_dir_all(&out).unwrap();
    let text = lab::write_report(&out, &m, &r).unwrap();
    let _ = std::fs::remove_dir_all(&out);
    eprintln!(
        "{manifest}, model rolling {rolling:?} ({:.0} s):\n{text}",
        t0.elapsed().as_secs_f64()
    );
    (r.comparison, text)
}

fn feature<'a>(c: &'a Comparison, name: &str) -> &'a sandrubber::analysis::lab::FeatureRow {
    c.features.iter().find(|f| f.name == name).unwrap()
}

#[test]
fn yade_rolling_measurement_flags_the_model_without_rolling() {
    let prov = std::fs::read_to_string(root().join("reference/mini_shear_rolling/provenance.json"))
        .unwrap();
    assert!(
        prov.contains(&format!("--mu-r {MU_R} ")),
        "the committed measurement is not the μr = {MU_R} one"
    );
    // 1. Without rolling resistance the model must fail, in rolling resistance's direction:
    //    z = (model − measured)/σ below −threshold for peak τ, the dilation angle and the final
    //    dilation (YADE with μr = 0.3: about twice the peak τ and the plate rise of μr = 0), and
    //    the peak and residual phases outside the noise. The residual τ is lower too (measured
    //    z = −4.0) but its band over three packings is wide (±13 kPa): only its sign is asserted.
    let (c, text) = compare("reference/mini_shear_rolling/measurement.toml", None);
    assert!(text.contains("verdict: the model fails"), "{text}");
    for name in ["peak_tau", "dilation_angle", "final_dv"] {
        let f = feature(&c, name);
        assert!(
            f.fails && f.z < -c.threshold && f.simulated < f.measured,
            "{name}: expected the model below the measurement outside the noise, got z = {:.2}\n{text}",
            f.z
        );
    }
    let res = feature(&c, "residual_tau");
    assert!(res.z < -2.0, "residual_tau: z = {:.2}\n{text}", res.z);
    for key in ["peak", "residual"] {
        let p = c.phases.iter().find(|p| p.phase.key() == key).unwrap();
        assert!(
            p.fails,
            "phase {key}: expected outside the noise (z τ {:.2}, z dv {:.2})\n{text}",
            p.z_tau, p.z_dv
        );
    }
    // 2. With the effect the measurement holds, the model is within the noise everywhere.
    let (c2, text2) = compare("reference/mini_shear_rolling/measurement.toml", Some(MU_R));
    assert!(
        text2.contains("within the combined noise everywhere"),
        "{text2}"
    );
    for name in ["peak_tau", "dilation_angle", "final_dv"] {
        let (a, b) = (feature(&c, name).z, feature(&c2, name).z);
        assert!(
            b.abs() < 0.5 * a.abs(),
            "{name}: |z| with rolling {b:.2} not well below without {a:.2}"
        );
    }
    // 3. Null case: YADE with μr = 0 (same script, zero rolling moment) against the model
    //    without the effect: the same specimens in two codes, within the noise.
    let (_, text3) = compare(
        "reference/mini_shear_rolling/without_rolling/measurement.toml",
        None,
    );
    assert!(
        text3.contains("within the combined noise everywhere"),
        "{text3}"
    );
}

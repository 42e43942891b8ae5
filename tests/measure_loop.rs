//! The measurement loop at micro scale (`scenarios/shear_micro.toml`, ~5–10 s per run on 2
//! cores): `synth` writes a measurement with a hidden effect, `compare` finds the model without
//! it outside the combined noise; a measurement made without a hidden effect (another packing)
//! is within the noise. The four model runs are shared by both cases through a scratch cache.

use std::path::PathBuf;
use std::process::Command;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn sandrubber(args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_sandrubber"))
        .current_dir(root())
        .args(args)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(
        out.status.success(),
        "sandrubber {args:?} failed: {}\n{text}",
        String::from_utf8_lossy(&out.stderr)
    );
    text
}

#[test]
fn compare_flags_a_hidden_effect_and_passes_the_null_case() {
    let tmp = std::env::temp_dir().join(format!("sandrubber-loop-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&tmp);
    let p = |s: &str| tmp.join(s).display().to_string();
    let cache = p("cache");
    // Packing seed 11 is not among the model's seeds 1–4: the measurement is another specimen.
    sandrubber(&[
        "synth",
        "--config",
        "scenarios/shear_micro.toml",
        "--hidden",
        "rolling_resistance=0.3",
        "--noise",
        "1 kPa",
        "--seed",
        "11",
        "--out",
        &p("hidden"),
    ]);
    sandrubber(&[
        "synth",
        "--config",
        "scenarios/shear_micro.toml",
        "--noise",
        "1 kPa",
        "--seed",
        "11",
        "--out",
        &p("null"),
    ]);
    // Four packings: with three, Student's t allows a wide band but the pointwise spread of the
    // vertical displacement estimated from three runs is itself too uncertain (a null case
    // failed its peak phase at z = 5.5 > 4.3 in trials); four gave z ≤ 1.6 for the null case.
    let seeds = "1,2,3,4";
    let hidden = sandrubber(&[
        "compare",
        &p("hidden/measurement.toml"),
        "--config",
        "scenarios/shear_micro.toml",
        "--seeds",
        seeds,
        "--cache",
        &cache,
        "--out",
        &p("cmp-hidden"),
    ]);
    let null = sandrubber(&[
        "compare",
        &p("null/measurement.toml"),
        "--config",
        "scenarios/shear_micro.toml",
        "--seeds",
        seeds,
        "--cache",
        &cache,
        "--out",
        &p("cmp-null"),
    ]);
    eprintln!("{hidden}\n{null}");
    // Rolling resistance μr = 0.3 on sand makes the micro specimen dilate about three times as
    // much (final rise 0.45 mm against 0.16 ± 0.06 mm over four packings): it must fail there.
    assert!(hidden.contains("verdict: the model fails"), "{hidden}");
    let features = std::fs::read_to_string(tmp.join("cmp-hidden/compare_features.csv")).unwrap();
    let final_dv = features
        .lines()
        .find(|l| l.starts_with("final_dv,"))
        .unwrap();
    assert!(final_dv.ends_with(",true"), "{final_dv}");
    // The null case: the same model on another packing is one more draw from the model's band.
    assert!(
        null.contains("within the combined noise everywhere"),
        "{null}"
    );
    for d in ["cmp-hidden", "cmp-null"] {
        for f in ["compare.png", "compare_phases.csv", "compare.txt"] {
            assert!(tmp.join(d).join(f).is_file(), "{d}/{f} missing");
        }
    }
    // Reuse: the second comparison read the four model runs from the cache.
    let n = std::fs::read_dir(&cache).unwrap().count();
    assert_eq!(n, 4, "expected one cached run per seed");
    let _ = std::fs::remove_dir_all(&tmp);
}

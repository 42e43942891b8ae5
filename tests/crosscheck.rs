//! Cross-check against YADE and LIGGGHTS: every case is run by our engine and compared with its
//! committed reference in `reference/<case>/` (fails beyond the case's tolerances), and the summary
//! table is snapshot (`tests/snapshots/`, numbers rounded by `compare::rounded` so the snapshot is
//! the same on every machine). When `yade` (and `liggghts`) is on the PATH, the quick cases are
//! also run live and must reproduce the committed references within the same tolerances; when it
//! is absent, one line says the committed references were used. The statistical deposition is
//! compared with its committed references only (live it takes ~1.5 min: `sandrubber crosscheck
//! --all --live`).

use sandrubber::harness::{self, cases::Code, compare, external, Options};
use std::path::PathBuf;

fn out_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!(
        "sandrubber-test-crosscheck-{}-{tag}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn options(out: PathBuf, live: Vec<Code>) -> Options {
    Options {
        cases: Vec::new(),
        all: true,
        live,
        write_reference: false,
        out,
        reference_dir: harness::default_reference_dir(),
        artefacts: false,
    }
}

#[test]
fn cases_agree_with_committed_references() {
    let out = out_dir("committed");
    let opts = options(out.clone(), Vec::new());
    for case in harness::cases::all() {
        let rep = harness::run_case(&case, &opts, &mut |_| {})
            .unwrap_or_else(|e| panic!("case {}: {e}", case.id));
        insta::assert_snapshot!(case.id, rep.text(compare::rounded, false));
        assert!(
            rep.passed(),
            "case {} beyond tolerance:\n{}",
            case.id,
            rep.text(compare::sci, true)
        );
    }
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn live_runs_reproduce_committed_references() {
    let live: Vec<Code> = [Code::Yade, Code::Liggghts]
        .into_iter()
        .filter(|&c| external::available(c))
        .collect();
    if !live.contains(&Code::Yade) {
        println!("yade is not on the PATH: compared against the committed references only");
        return;
    }
    let out = out_dir("live");
    let opts = options(out.clone(), live);
    for case in harness::cases::all().into_iter().filter(|c| c.quick) {
        let rep = harness::run_case(&case, &opts, &mut |_| {})
            .unwrap_or_else(|e| panic!("case {}: {e}", case.id));
        assert!(
            !rep.drift.is_empty(),
            "case {}: no committed reference to compare the live run with:\n{}",
            case.id,
            rep.text(compare::sci, true)
        );
        assert!(
            rep.passed(),
            "case {}: live run beyond tolerance or drifted from the committed reference:\n{}",
            case.id,
            rep.text(compare::sci, true)
        );
    }
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn missing_reference_is_a_clear_error() {
    let out = out_dir("missing");
    let empty = out.join("no-references");
    std::fs::create_dir_all(&empty).unwrap();
    let mut opts = options(out.clone(), Vec::new());
    opts.reference_dir = empty.clone();
    let case = harness::cases::find("settle_damped").unwrap();
    let rep = harness::run_case(&case, &opts, &mut |_| {}).unwrap();
    assert!(!rep.passed());
    let want = empty.join("settle_damped").join("yade_history.csv");
    assert!(
        rep.errors
            .iter()
            .any(|e| e.contains("missing reference file") && e.contains(&*want.to_string_lossy())),
        "{:?}",
        rep.errors
    );
    let _ = std::fs::remove_dir_all(&out);
}

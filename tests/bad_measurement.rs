//! The catalog of bad measurements in `tests/bad_measurement/`: each manifest must be refused by
//! `sandrubber measurement` and by `sandrubber compare` with exit code 2 and one message that
//! names the file (the manifest or the CSV it points to) and contains the catalog's `# expect:`
//! text — never a panic, and `compare` must leave no output folder behind.

use std::path::{Path, PathBuf};
use std::process::Command;

/// The catalog must keep at least this many kinds of mistake (the issue asks for ≥ 8).
const MIN_CASES: usize = 8;

fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_sandrubber"));
    c.env_remove("RUST_BACKTRACE");
    c
}

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn cases() -> Vec<(PathBuf, String)> {
    let dir = root().join("tests/bad_measurement");
    let mut v: Vec<PathBuf> = std::fs::read_dir(&dir)
        .expect("catalog folder")
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    v.sort();
    v.into_iter()
        .map(|p| {
            let text = std::fs::read_to_string(&p).unwrap();
            let mut lines = text.lines();
            let expect = lines
                .next()
                .and_then(|l| l.strip_prefix("# expect:"))
                .unwrap_or_else(|| panic!("{}: line 1 must be `# expect: …`", p.display()))
                .trim()
                .to_string();
            assert!(
                lines.next().is_some_and(|l| l.starts_with("# why:")),
                "{}: line 2 must be `# why: …`",
                p.display()
            );
            (p, expect)
        })
        .collect()
}

fn check_refusal(
    p: &Path,
    expect: &str,
    out: &std::process::Output,
    what: &str,
) -> Result<(), String> {
    let err = String::from_utf8_lossy(&out.stderr);
    let name = p.display().to_string();
    if out.status.code() != Some(2) {
        return Err(format!(
            "{name} ({what}): exit {:?}, expected 2; stderr: {err}",
            out.status.code()
        ));
    }
    if err.contains("panicked") || err.contains("RUST_BACKTRACE") {
        return Err(format!("{name} ({what}): panicked: {err}"));
    }
    let lines: Vec<&str> = err.lines().filter(|l| l.starts_with("error:")).collect();
    if lines.len() != 1 {
        return Err(format!(
            "{name} ({what}): expected one error line, got: {err}"
        ));
    }
    if !lines[0].contains("tests/bad_measurement/") {
        return Err(format!(
            "{name} ({what}): the message does not name the file: {err}"
        ));
    }
    if !lines[0].contains(expect) {
        return Err(format!("{name} ({what}): expected '{expect}' in: {err}"));
    }
    Ok(())
}

#[test]
fn every_bad_measurement_is_refused_with_one_clear_message_and_no_output() {
    let cases = cases();
    assert!(cases.len() >= MIN_CASES, "only {} cases", cases.len());
    let tmp = std::env::temp_dir().join(format!("sandrubber-badmeas-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&tmp);
    let mut failures = Vec::new();
    for (k, (p, expect)) in cases.iter().enumerate() {
        let rel = p.strip_prefix(root()).unwrap().to_path_buf();
        let out = bin()
            .current_dir(root())
            .arg("measurement")
            .arg(&rel)
            .output()
            .unwrap();
        if let Err(e) = check_refusal(&rel, expect, &out, "measurement") {
            failures.push(e);
        }
        let dir = tmp.join(format!("c{k}"));
        let out = bin()
            .current_dir(root())
            .args(["compare"])
            .arg(&rel)
            .args([
                "--config",
                "scenarios/shear_micro.toml",
                "--no-cache",
                "--out",
            ])
            .arg(&dir)
            .output()
            .unwrap();
        if let Err(e) = check_refusal(&rel, expect, &out, "compare") {
            failures.push(e);
        }
        if dir.exists() {
            failures.push(format!(
                "{}: compare left {} behind",
                rel.display(),
                dir.display()
            ));
        }
    }
    let _ = std::fs::remove_dir_all(&tmp);
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

#[test]
fn the_good_record_reads_back_in_si() {
    // good.csv with the catalog's valid manifest: mm → m and kPa → Pa exactly as typed.
    let dir = std::env::temp_dir().join(format!("sandrubber-goodmeas-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::copy(
        root().join("tests/bad_measurement/good.csv"),
        dir.join("good.csv"),
    )
    .unwrap();
    let manifest = std::fs::read_to_string(root().join("tests/bad_measurement/missing_sign.toml"))
        .unwrap()
        .replace(
            "area_corrected = false",
            "area_corrected = false\nvertical_positive = \"compression\"",
        );
    std::fs::write(dir.join("m.toml"), manifest).unwrap();
    let m =
        sandrubber::io::measurement::load(&dir.join("m.toml")).unwrap_or_else(|e| panic!("{e}"));
    let sandrubber::io::measurement::Data::DirectShear { conditions, curves } = &m.data else {
        panic!("not a direct shear")
    };
    // Unit factors are exact decimal scalings: within a few ulps (1e-15 relative).
    assert!((conditions.box_diameter - 7e-3).abs() < 1e-17);
    assert!((conditions.normal_stress - 1e5).abs() < 1e-9);
    assert!((curves[0].dh[1] - 1e-4).abs() < 1e-18);
    assert!((curves[0].tau[2] - 95e3).abs() < 1e-9);
    // "compression" positive: the recorded +0.004 mm is a dilation of −4 µm.
    assert!((curves[0].dv[1] + 4e-6).abs() < 1e-18);
    let _ = std::fs::remove_dir_all(&dir);
}

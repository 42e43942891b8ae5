//! The catalog of bad scenario files in `tests/bad_scenarios/`: each must be refused by
//! `sandrubber check` and `sandrubber run` with exit code 2 and a message that names the file and
//! the field, never with a panic. Every shipped example in `scenarios/` must pass `check`.
//!
//! Each catalog file starts with two comment lines:
//!
//! ```text
//! # expect: <substring the error message must contain>
//! # why: <what is wrong>
//! ```
//!
//! and may add further `# expect:` lines in its leading comment block; all must be found.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const MIN_CASES: usize = 24;

fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_sandrubber"));
    // A panic must show its "run with `RUST_BACKTRACE=1`" note, which the test looks for.
    c.env_remove("RUST_BACKTRACE");
    c
}

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The `.toml` files directly in `dir`, sorted by name.
fn toml_files(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("cannot list {}: {e}", dir.display()))
        .map(|e| e.expect("directory entry").path())
        .filter(|p| p.is_file() && p.extension().is_some_and(|x| x == "toml"))
        .collect();
    v.sort();
    v
}

/// The `# expect:` substrings of a catalog file, or what is wrong with its header.
fn expectations(path: &Path) -> Result<Vec<String>, String> {
    let bytes = std::fs::read(path).map_err(|e| format!("cannot read: {e}"))?;
    let text = String::from_utf8_lossy(&bytes);
    let lines: Vec<&str> = text.lines().collect();
    let first = lines.first().copied().unwrap_or("");
    let Some(e) = first.strip_prefix("# expect:") else {
        return Err(format!(
            "line 1 must be `# expect: <substring>`, got {first:?}"
        ));
    };
    let second = lines.get(1).copied().unwrap_or("");
    if !second.starts_with("# why:") || second["# why:".len()..].trim().is_empty() {
        return Err(format!(
            "line 2 must be `# why: <what is wrong>`, got {second:?}"
        ));
    }
    let mut out = vec![e.trim().to_string()];
    for l in lines[2..].iter().take_while(|l| l.starts_with('#')) {
        if let Some(e) = l.strip_prefix("# expect:") {
            out.push(e.trim().to_string());
        }
    }
    if out.iter().any(|e| e.is_empty()) {
        return Err("an `# expect:` line is empty".into());
    }
    Ok(out)
}

fn code(o: &Output) -> String {
    match o.status.code() {
        Some(c) => c.to_string(),
        None => "none (killed by a signal)".into(),
    }
}

/// What is wrong with the output of a command on a bad file (empty: nothing).
fn problems(o: &Output, path: &Path, expect: &[String]) -> Vec<String> {
    let stderr = String::from_utf8_lossy(&o.stderr);
    let mut p = Vec::new();
    if o.status.code() != Some(2) {
        p.push(format!("exit code {} (expected 2)", code(o)));
    }
    if !stderr.contains(&path.display().to_string()) {
        p.push("stderr does not name the file".into());
    }
    for e in expect {
        if !stderr.contains(e.as_str()) {
            p.push(format!("stderr lacks {e:?}"));
        }
    }
    for bad in ["panicked", "RUST_BACKTRACE"] {
        if stderr.contains(bad) {
            p.push(format!("stderr contains {bad:?}"));
        }
    }
    p
}

fn one_line(s: &[u8]) -> String {
    String::from_utf8_lossy(s).trim().replace('\n', " | ")
}

#[test]
fn bad_scenarios_are_refused_with_a_clear_message() {
    let dir = root().join("tests/bad_scenarios");
    let files = toml_files(&dir);
    assert!(
        files.len() >= MIN_CASES,
        "the catalog {} has {} files, expected at least {MIN_CASES}",
        dir.display(),
        files.len()
    );
    let tmp = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("bad_scenarios_run");
    let mut failures = Vec::new();
    for path in &files {
        let name = path
            .file_name()
            .expect("file name")
            .to_string_lossy()
            .to_string();
        let expect = match expectations(path) {
            Ok(e) => e,
            Err(why) => {
                failures.push(format!("{name}: bad catalog header: {why}"));
                continue;
            }
        };

        let o = bin()
            .arg("check")
            .arg(path)
            .output()
            .expect("cannot start sandrubber");
        let p = problems(&o, path, &expect);
        if !p.is_empty() {
            failures.push(format!(
                "{name}: check: {}; stderr: {}",
                p.join("; "),
                one_line(&o.stderr)
            ));
        }

        // `run` must refuse the file before it creates the run folder.
        let case_tmp = tmp.join(path.file_stem().expect("file stem"));
        let _ = std::fs::remove_dir_all(&case_tmp);
        std::fs::create_dir_all(&case_tmp).expect("cannot create the temporary folder");
        let out = case_tmp.join("x");
        let o = bin()
            .arg("run")
            .arg(path)
            .arg("--out")
            .arg(&out)
            .output()
            .expect("cannot start sandrubber");
        let mut p = problems(&o, path, &expect);
        if out.exists() {
            p.push(format!("left the run folder {} behind", out.display()));
        }
        if !p.is_empty() {
            failures.push(format!(
                "{name}: run: {}; stderr: {}",
                p.join("; "),
                one_line(&o.stderr)
            ));
        }
        let _ = std::fs::remove_dir_all(&case_tmp);
    }
    assert!(
        failures.is_empty(),
        "{} of {} bad scenario files not handled as expected:\n{}",
        failures.len(),
        files.len(),
        failures.join("\n")
    );
}

#[test]
fn shipped_scenarios_pass_check() {
    let dir = root().join("scenarios");
    let files = toml_files(&dir);
    assert!(!files.is_empty(), "no scenario files in {}", dir.display());
    let mut failures = Vec::new();
    for path in &files {
        let name = path.file_name().unwrap().to_string_lossy().to_string();
        if name.starts_with("shear_") {
            // Direct-shear run files (presets) have their own reader.
            let text = std::fs::read_to_string(path).unwrap();
            if let Err(e) = sandrubber::scenario::shear::config::from_str(&text, &name) {
                failures.push(format!("{}: {e}", path.display()));
            }
            continue;
        }
        let o = bin()
            .arg("check")
            .arg(path)
            .output()
            .expect("cannot start sandrubber");
        if !o.status.success() {
            failures.push(format!(
                "{}: exit code {}; stderr: {}",
                path.display(),
                code(&o),
                one_line(&o.stderr)
            ));
        }
    }
    assert!(
        failures.is_empty(),
        "shipped scenarios refused by check:\n{}",
        failures.join("\n")
    );
}

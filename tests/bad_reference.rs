//! The catalog of bad committed references in `tests/bad_reference/`: each folder is a
//! reference root holding a broken `clump_drop/` (history CSV or provenance). `sandrubber
//! crosscheck clump_drop --reference FOLDER` must fail with exit code 2 and one error that names
//! the broken file and contains the catalog's `expect:` text — never a panic, never a table of
//! comparisons against a file that should not have been read.

use std::path::PathBuf;
use std::process::Command;

/// The catalog must keep at least this many kinds of mistake.
const MIN_CASES: usize = 12;

#[test]
fn every_bad_reference_is_refused_with_its_file_and_what_was_expected() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let dir = root.join("tests/bad_reference");
    let mut cases: Vec<PathBuf> = std::fs::read_dir(&dir)
        .expect("catalog folder")
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_dir())
        .collect();
    cases.sort();
    assert!(cases.len() >= MIN_CASES, "{} cases", cases.len());
    let tmp = std::env::temp_dir().join(format!("sandrubber-badref-{}", std::process::id()));
    let mut failures = Vec::new();
    for case in &cases {
        let name = case.file_name().unwrap().to_string_lossy().to_string();
        let readme = std::fs::read_to_string(case.join("README")).unwrap();
        let expect = readme
            .lines()
            .find_map(|l| l.strip_prefix("expect: "))
            .unwrap_or_else(|| panic!("{name}/README has no `expect: ` line"));
        assert!(readme.lines().any(|l| l.starts_with("why: ")), "{name}");
        let rel = format!("tests/bad_reference/{name}");
        let out = Command::new(env!("CARGO_BIN_EXE_sandrubber"))
            .current_dir(&root)
            .env_remove("RUST_BACKTRACE")
            .args(["crosscheck", "clump_drop", "--reference", &rel, "--out"])
            .arg(tmp.join(&name))
            .output()
            .unwrap();
        let text = format!(
            "{}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
        let errors: Vec<&str> = text
            .lines()
            .map(str::trim_start)
            .filter(|l| l.starts_with("error: ") && l.contains(&rel))
            .collect();
        if out.status.code() != Some(2) {
            failures.push(format!("{name}: exit {:?}: {text}", out.status.code()));
        } else if text.contains("panicked") {
            failures.push(format!("{name}: panicked: {text}"));
        } else if errors.len() != 1 {
            failures.push(format!(
                "{name}: expected one error naming {rel}, got: {text}"
            ));
        } else if !errors[0].contains(expect) {
            failures.push(format!("{name}: expected '{expect}' in: {}", errors[0]));
        } else if text.contains("| pass") || text.lines().any(|l| l.contains("YADE  ")) {
            failures.push(format!("{name}: compared against a refused file: {text}"));
        }
    }
    let _ = std::fs::remove_dir_all(&tmp);
    assert!(failures.is_empty(), "{}", failures.join("\n\n"));
}

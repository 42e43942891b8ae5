//! Bad command-line flags: each ends with exit code 2 and an error naming the flag and what was
//! expected, never a panic, and no run folder is created.

use std::process::Command;

#[test]
fn bad_flags_are_refused_by_name() {
    let out = std::env::temp_dir().join(format!("sandrubber-bad-flags-{}", std::process::id()));
    let o = out.to_str().unwrap();
    // (arguments, a piece of the message that names what is wrong)
    let cases: &[(&[&str], &str)] = &[
        (&["shear", "--threads", "0", "--out", o], "--threads"),
        (&["shear", "--threads", "many", "--out", o], "--threads"),
        (&["shear", "--stress", "abc", "--out", o], "--stress"),
        (&["shear", "--stress=-5kPa", "--out", o], "--stress"),
        (
            &["shear", "--stress", "100 kpa", "--out", o],
            "unknown unit 'kpa'",
        ),
        (&["shear", "--rubber", "1.5", "--out", o], "rubber_fraction"),
        (&["shear", "--rubber", "nan", "--out", o], "rubber_fraction"),
        (&["shear", "--rubber", "ten", "--out", o], "--rubber"),
        (&["shear", "--variant", "cubes", "--out", o], "--variant"),
        (&["shear", "--preset", "huge", "--out", o], "--preset"),
        (
            &["shear", "--seed", "-1", "--out", o],
            "unexpected argument",
        ),
        (
            &["shear", "--checkpoint-every", "often", "--out", o],
            "--checkpoint-every",
        ),
        (
            &["shear", "--resume", o, "--seed", "3"],
            "cannot be used with",
        ),
        (&["run", "--resume", o, "--force"], "cannot be used with"),
        (&["sweep", "--rubber", "2", "--out", o], "--rubber"),
        (&["shapes", "--ratio", "0", "--out", o], "ratio"),
        (&["shapes", "--distance", "500", "--out", o], "distance"),
        (
            &["crosscheck", "no_such_case", "--out", o],
            "unknown case 'no_such_case'",
        ),
        (&["bench", "--spheres", "0", "--ours-only"], "--spheres"),
        (&["frobnicate"], "unrecognized subcommand"),
    ];
    for (args, expect) in cases {
        let _ = std::fs::remove_dir_all(&out);
        let r = Command::new(env!("CARGO_BIN_EXE_sandrubber"))
            .args(*args)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&r.stderr);
        assert_eq!(r.status.code(), Some(2), "{args:?}: {err}");
        assert!(
            err.contains(expect),
            "{args:?}: expected '{expect}' in: {err}"
        );
        assert!(!err.contains("panicked"), "{args:?}: {err}");
        assert!(!out.exists(), "{args:?}: left a run folder");
    }
}

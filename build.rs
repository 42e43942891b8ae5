// Records the git commit (if the crate is built from a checkout) for the run manifest.
fn main() {
    println!("cargo:rerun-if-changed=.git/HEAD");
    println!("cargo:rerun-if-changed=.git/refs");
    if let Ok(out) = std::process::Command::new("git")
        .args(["rev-parse", "--short=12", "HEAD"])
        .output()
    {
        if out.status.success() {
            let c = String::from_utf8_lossy(&out.stdout).trim().to_string();
            println!("cargo:rustc-env=SANDRUBBER_GIT_COMMIT={c}");
        }
    }
}

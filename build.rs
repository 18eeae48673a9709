//! Records the git revision the binary was built from, for run provenance.
fn main() {
    // A position-dependent executable: the PIE default left 94,000 relocations for the
    // loader to apply at every start (`perf stat eventpro --version`: 3.4-6.5 ms of CPU, and
    // 1.7-1.9 ms without them).
    // Linux only, where the objects (position-independent anyway) link either way.
    if std::env::var("CARGO_CFG_TARGET_OS").as_deref() == Ok("linux") {
        println!("cargo:rustc-link-arg-bins=-no-pie");
    }
    // A build without .git (a container image) is told its revision.
    println!("cargo:rerun-if-env-changed=EVENTPRO_GIT_REVISION");
    if let Some(rev) = std::env::var("EVENTPRO_GIT_REVISION").ok().filter(|r| !r.trim().is_empty()) {
        println!("cargo:rustc-env=EVENTPRO_GIT_REVISION={}", rev.trim());
        return;
    }
    let rev = std::process::Command::new("git")
        .args(["describe", "--always", "--dirty", "--abbrev=12"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .filter(|s| !s.is_empty())
        .unwrap_or_else(|| "unknown".into());
    println!("cargo:rustc-env=EVENTPRO_GIT_REVISION={rev}");
    println!("cargo:rerun-if-changed=.git/HEAD");
    println!("cargo:rerun-if-changed=.git/index");
    // An edit to any source makes the tree dirty: describe it again (cargo scans these
    // directories recursively).
    for dir in ["src", "graph", "operators", "cer", "events", "sim", "reports", "Cargo.toml"] {
        println!("cargo:rerun-if-changed={dir}");
    }
}

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

pub fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

pub fn fixtures() -> PathBuf {
    repo().join("tests/fixtures")
}

/// `../shared/data` (or `EVENTPRO_DATA`), when present.
pub fn shared_data() -> Option<PathBuf> {
    let candidates = [std::env::var("EVENTPRO_DATA").ok().map(PathBuf::from), Some(repo().join("../shared/data"))];
    candidates.into_iter().flatten().find(|d| d.join("manifest.json").exists())
}

/// A fresh temporary directory for one test.
pub fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("eventpro-it-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

pub fn eventpro(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_eventpro")).args(args).current_dir(repo()).output().expect("run eventpro")
}

pub fn text(o: &Output) -> String {
    format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr))
}

/// Reads a CSV table as lines (tables are small in tests).
pub fn read_lines(path: &Path) -> Vec<String> {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display())).lines().map(String::from).collect()
}

/// The index of column `name` in a CSV `header` line (panics naming the header).
pub fn column(header: &str, name: &str) -> usize {
    header.split(',').position(|c| c == name).unwrap_or_else(|| panic!("no column `{name}` in {header}"))
}

/// Runs `rerun rrd verify` when the Rerun CLI is installed; says so when it is not.
pub fn verify_rrd(path: &Path) {
    match Command::new("rerun").args(["rrd", "verify"]).arg(path).output() {
        Ok(o) => assert!(o.status.success(), "rerun rrd verify {} failed:\n{}", path.display(), text(&o)),
        Err(_) => println!("SKIP rrd verify: `rerun` CLI not installed (pip install rerun-sdk==0.36.3)"),
    }
}

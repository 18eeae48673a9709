use std::path::Path;
use std::process::ExitCode;

use anyhow::Context;

/// Opens every `.rrd` of a run directory (or the given `.rrd`) in the Rerun viewer.
pub fn view(run: &Path) -> anyhow::Result<ExitCode> {
    let files: Vec<_> = if run.extension().is_some_and(|e| e == "rrd") {
        vec![run.to_path_buf()]
    } else {
        let logs = run.join("logs");
        let mut v: Vec<_> = std::fs::read_dir(&logs)
            .with_context(|| format!("{} has no logs/ folder: is it a run directory (runs/<name>/<trial>)?", run.display()))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|e| e == "rrd"))
            .collect();
        v.sort();
        v
    };
    if files.is_empty() {
        anyhow::bail!("no .rrd recordings in {}", run.display());
    }
    match std::process::Command::new("rerun").args(&files).status() {
        Ok(s) if s.success() => Ok(ExitCode::SUCCESS),
        Ok(s) => anyhow::bail!("the rerun viewer exited with {s}"),
        Err(_) => {
            eprintln!(
                "The Rerun viewer is not installed. Install the matching version with\n  pip install rerun-sdk==0.36.3\nthen run\n  rerun {}",
                files.iter().map(|f| f.display().to_string()).collect::<Vec<_>>().join(" ")
            );
            Ok(ExitCode::FAILURE)
        }
    }
}

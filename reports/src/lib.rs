//! The paper's evaluation figures from finished runs: reads each experiment's run
//! directories (`<runs>/<graph name>/<trial>/`: `tables/speed_estimates.parquet`,
//! `provenance.json`), aggregates, renders PNG panels like the paper's (plotters), writes the
//! table behind each figure as CSV, and a `REPORT.md` stating per figure what made it and the
//! paper's reported values beside ours, labelled "paper".

mod data;
mod fig14;
mod fig15;
mod fig16;
mod fig17;
pub mod manifest;
pub mod merge;
mod plot;
mod trials;

use std::path::{Path, PathBuf};

pub use data::{Estimate, TrialData, host_text, load_experiment};
pub use manifest::{ExpectedTrial, Manifest};
pub use merge::RunSet;

#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    #[error("{path}: {message}")]
    Io { path: PathBuf, message: String },
    #[error("{path}: {message}")]
    Table { path: PathBuf, message: String },
    #[error("figure {figure}: {message}")]
    Plot { figure: String, message: String },
    #[error("no TrueType font found (looked in {looked}); set EVENTPRO_FONT to a .ttf file")]
    NoFont { looked: String },
}

/// What the report says about how it was made.
#[derive(Clone, Debug, Default)]
pub struct Context {
    /// `full` or `quick` (or whatever the caller ran).
    pub profile: String,
    pub git_revision: String,
    pub date: String,
    pub machine: String,
    /// Wall time of running the experiments, if they were run in this invocation.
    pub run_wall_s: Option<f64>,
}

/// One figure's outcome.
#[derive(Clone, Debug)]
pub struct FigureOutput {
    pub name: String,
    pub png: PathBuf,
    pub csv: PathBuf,
    pub markdown: String,
}

/// Builds every figure whose experiment has trials in `runs`, into `out` (`figures/`,
/// `data/`, `REPORT.md`). Experiments without runs are listed as not run, and trials the
/// manifests expect but `runs` lacks as missing (also in `data/missing_trials.csv`).
pub fn build_report(runs: &RunSet, out: &Path, ctx: &Context) -> Result<Vec<FigureOutput>, ReportError> {
    for d in [out.join("figures"), out.join("data")] {
        std::fs::create_dir_all(&d).map_err(|e| ReportError::Io { path: d.clone(), message: e.to_string() })?;
    }
    plot::register_font()?;
    let mut figures = Vec::new();
    let mut missing = Vec::new();
    // Each figure's experiment, the companion experiment it also draws from (if any), and its builder.
    for (graph, companion, build) in [
        ("fig14_overall", None, (|t, _, o| fig14::build(t, o)) as FigureFn),
        ("fig15_robustness", None, |t, _, o| fig15::build(t, o)),
        ("fig16_commands", Some("fig16_events"), fig16::build),
        ("fig17_localization", None, |t, _, o| fig17::build(t, o)),
        ("fig18_conditions", Some("fig18_rain"), fig17::build_conditions),
    ] {
        let trials = runs.trials(graph);
        if trials.is_empty() {
            missing.push(graph);
            continue;
        }
        let companion = companion.map_or(&[][..], |c| runs.trials(c));
        figures.push(build(trials, companion, out)?);
    }
    let trials_section = trials::write(runs, &out.join("data"))?;
    let report = render_markdown(&figures, &missing, &trials_section, runs, ctx);
    let path = out.join("REPORT.md");
    std::fs::write(&path, report).map_err(|e| ReportError::Io { path, message: e.to_string() })?;
    Ok(figures)
}

/// A figure from its experiment's trials and its companion experiment's.
type FigureFn = fn(&[TrialData], &[TrialData], &Path) -> Result<FigureOutput, ReportError>;

fn render_markdown(figures: &[FigureOutput], missing: &[&str], trials_section: &str, runs: &RunSet, ctx: &Context) -> String {
    let mut s = String::new();
    s.push_str("# EventPro: the paper's evaluation, regenerated\n\n");
    s.push_str(&format!(
        "Profile `{}`; eventpro at git revision `{}`; generated {}; machine: {}.\n",
        ctx.profile, ctx.git_revision, ctx.date, ctx.machine
    ));
    if let Some(w) = ctx.run_wall_s {
        s.push_str(&format!("Running the experiments took {w:.0} s of wall time on this machine.\n"));
    }
    let roots: Vec<String> = runs.roots.iter().map(|r| format!("`{}`", r.display())).collect();
    s.push_str(&format!(
        "Runs: {} (each trial directory holds its resolved graph, provenance and tables).\n\n\
         Every number below comes from running the code on the simulator; values labelled **paper** are the \
         paper's own reported results (real recordings), printed for comparison only.\n\n",
        roots.join(", ")
    ));
    s.push_str(trials_section);
    for f in figures {
        s.push_str(&f.markdown);
        s.push('\n');
    }
    for m in missing {
        s.push_str(&format!("## {m}\n\nNot run: no trials of `{m}` in the run trees.\n\n"));
    }
    s
}

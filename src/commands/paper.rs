//! `eventpro paper-figures`: every experiment of the paper's evaluation, trials in parallel,
//! unchanged trials skipped, then the report; `eventpro report`: the report alone.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use anyhow::Context;
use eventpro_graph::compose::{Composed, Trial};
use eventpro_graph::run::{host_description, load, plan, resolved_text, rfc3339, run_trial};
use eventpro_graph::runtime::Progress;
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;

pub struct PaperArgs<'a> {
    pub experiments: &'a Path,
    pub quick: bool,
    pub out: Option<&'a Path>,
    pub jobs: Option<usize>,
    pub quiet: bool,
}

/// The graph files to run: `experiments/*.yaml`, or for the quick profile the file of the
/// same name under `experiments/quick/` where there is one.
fn graph_files(dir: &Path, quick: bool) -> anyhow::Result<Vec<PathBuf>> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("{}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "yaml"))
        .collect();
    files.sort();
    Ok(files
        .into_iter()
        .map(|f| {
            let alt = dir.join("quick").join(f.file_name().unwrap_or_default());
            if quick && alt.exists() { alt } else { f }
        })
        .collect())
}

/// FNV-1a, 64 bit.
fn fnv(h: u64, bytes: &[u8]) -> u64 {
    bytes.iter().fold(h, |h, &b| (h ^ b as u64).wrapping_mul(0x0100_0000_01b3))
}

const FNV_START: u64 = 0xcbf2_9ce4_8422_2325;

enum Outcome {
    Ran,
    Skipped,
    Failed(String),
}

/// The trajectory models the localization experiments read (`model_file:
/// ../../models/<name>/lstm.json` beside `experiments/`): name, quick profile, training.
fn models(quick: bool) -> Vec<(&'static str, super::train_lstm::TrainArgs<'static>)> {
    use eventpro_localize::{ModelConfig, TrainParams};
    let config = |hidden| ModelConfig { history: 20, horizon: 10, hidden, layers: 1, rate_hz: 10.0, rotors: 0, use_commands: true };
    let args = |flights, validation, hidden, epochs| super::train_lstm::TrainArgs {
        script: None,
        flights,
        validation,
        altitude: (10.0, 50.0),
        accel: (1.0, 4.0),
        wind: (0.0, 3.0),
        measured_distance: None,
        config: config(hidden),
        train: TrainParams { epochs, ..TrainParams::default() },
        seed: 1,
        filtered_history: false,
        out: Path::new(""),
        code_key: None,
        quiet: true,
    };
    if quick { vec![("delivery_hex_quick", args(4, 2, 32, 4))] } else { vec![("delivery_hex", args(24, 6, 64, 15))] }
}

/// Trains each model the profile needs unless `<models>/<name>/lstm.json` was trained by
/// this very executable; returns a key of the models' contents for the trials' keys.
fn ensure_models(root: &Path, quick: bool, code: u64, quiet: bool) -> anyhow::Result<u64> {
    let mut key = code;
    for (name, mut args) in models(quick) {
        let dir = root.join(name);
        let json = dir.join("lstm.json");
        let current = std::fs::read_to_string(&json)
            .ok()
            .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
            .is_some_and(|v| v["data"]["code_key"].as_str() == Some(&format!("{code:016x}")));
        if !current {
            if !quiet {
                println!("training trajectory model {name} into {}", dir.display());
            }
            args.out = &dir;
            args.code_key = Some(code);
            super::train_lstm::train_lstm(&args)?;
        }
        key = fnv(key, &std::fs::read(&json).with_context(|| format!("{}", json.display()))?);
    }
    Ok(key)
}

pub fn paper_figures(a: &PaperArgs) -> anyhow::Result<ExitCode> {
    let started = Instant::now();
    let registry = eventpro_operators::registry();
    let build = super::build_info();
    let out = a.out.map(Path::to_path_buf).unwrap_or_else(|| PathBuf::from(if a.quick { "reports/out-quick" } else { "reports/out" }));
    let runs = out.join("runs");
    // The code half of each trial's key: this very executable (and the models it trained).
    let exe = std::env::current_exe().context("locating the eventpro executable")?;
    let code = fnv(FNV_START, &std::fs::read(&exe).with_context(|| format!("{}", exe.display()))?);
    let code = ensure_models(&a.experiments.join("../../models"), a.quick, code, a.quiet)?;
    let mut work: Vec<(std::sync::Arc<Composed>, Trial)> = Vec::new();
    for file in graph_files(a.experiments, a.quick)? {
        let e = load(&file, &[], registry).map_err(super::InvalidGraph)?;
        let composed = std::sync::Arc::new(e.composed);
        for t in e.trials {
            // Validate every trial before running any.
            plan(&composed, &t, registry).map_err(super::InvalidGraph)?;
            work.push((composed.clone(), t));
        }
    }
    let bar = if a.quiet { ProgressBar::hidden() } else { ProgressBar::new(work.len() as u64) };
    bar.set_style(ProgressStyle::with_template("{prefix:>8} [{bar:30}] {pos}/{len} trials, {elapsed} {msg}")?.progress_chars("=> "));
    bar.set_prefix("paper");
    let ran = AtomicUsize::new(0);
    let pool = rayon::ThreadPoolBuilder::new().num_threads(a.jobs.unwrap_or(0)).build()?;
    let outcomes: Vec<(String, Outcome)> = pool.install(|| {
        work.par_iter()
            .map(|(composed, trial)| {
                let label = format!("{}/{}", composed.doc.get("name").and_then(|n| n.as_str()).unwrap_or("?"), trial.name);
                let outcome = run_one(composed, trial, &runs, code, &build);
                if matches!(outcome, Outcome::Ran) {
                    ran.fetch_add(1, Ordering::Relaxed);
                }
                bar.set_message(label.clone());
                bar.inc(1);
                (label, outcome)
            })
            .collect()
    });
    bar.finish_and_clear();
    let run_wall = started.elapsed().as_secs_f64();
    let skipped = outcomes.iter().filter(|o| matches!(o.1, Outcome::Skipped)).count();
    let failed: Vec<&(String, Outcome)> = outcomes.iter().filter(|o| matches!(o.1, Outcome::Failed(_))).collect();
    for (label, o) in &failed {
        if let Outcome::Failed(msg) = o {
            eprintln!("error: trial {label}: {msg}");
        }
    }
    println!(
        "{} trials: {} run, {skipped} unchanged (skipped), {} failed, in {run_wall:.1} s",
        outcomes.len(),
        ran.load(Ordering::Relaxed),
        failed.len()
    );
    let ctx = report_context(if a.quick { "quick" } else { "full" }, Some(run_wall));
    let figures = eventpro_reports::build_report(&runs, &out, &ctx)?;
    for f in &figures {
        println!("figure {}: {} (data {})", f.name, f.png.display(), f.csv.display());
    }
    println!("report: {}", out.join("REPORT.md").display());
    Ok(if failed.is_empty() { ExitCode::SUCCESS } else { ExitCode::FAILURE })
}

/// Runs one trial unless its directory holds a complete run with the same key.
fn run_one(composed: &Composed, trial: &Trial, runs: &Path, code: u64, build: &eventpro_graph::run::BuildInfo) -> Outcome {
    let registry = eventpro_operators::registry();
    let plan = match plan(composed, trial, registry) {
        Ok(p) => p,
        Err(d) => return Outcome::Failed(d.to_string()),
    };
    let key = format!("{:016x}", fnv(code, resolved_text(composed, trial, &plan, build).as_bytes()));
    let dir = runs.join(&plan.spec.name).join(&trial.name);
    let complete = std::fs::read_to_string(dir.join("provenance.json")).is_ok_and(|p| p.contains("\"status\": \"complete\""));
    if complete && std::fs::read_to_string(dir.join("trial.key")).is_ok_and(|k| k.trim() == key) {
        return Outcome::Skipped;
    }
    match run_trial(composed, trial, plan, runs, build, &Progress::default()) {
        Ok(run) if run.outcome.complete() => match std::fs::write(run.dir.join("trial.key"), &key) {
            Ok(()) => Outcome::Ran,
            Err(e) => Outcome::Failed(format!("{}: {e}", run.dir.display())),
        },
        Ok(run) => Outcome::Failed(run.outcome.failures.iter().map(|f| f.to_string()).collect::<Vec<_>>().join("; ")),
        Err(e) => Outcome::Failed(e.to_string()),
    }
}

fn report_context(profile: &str, run_wall_s: Option<f64>) -> eventpro_reports::Context {
    eventpro_reports::Context {
        profile: profile.into(),
        git_revision: super::build_info().git_revision,
        date: rfc3339(std::time::SystemTime::now()),
        machine: eventpro_reports::host_text(&host_description()),
        run_wall_s,
    }
}

/// `eventpro report RUNS --out DIR`: figures and REPORT.md from existing runs.
pub fn report(runs: &Path, out: &Path) -> anyhow::Result<ExitCode> {
    let figures = eventpro_reports::build_report(runs, out, &report_context("existing runs", None))?;
    if figures.is_empty() {
        anyhow::bail!(
            "{}: no runs of fig14_overall, fig15_robustness, fig16_commands, fig17_localization or fig18_conditions (expected <runs>/<graph name>/<trial>/)",
            runs.display()
        );
    }
    for f in &figures {
        println!("figure {}: {}", f.name, f.png.display());
    }
    println!("report: {}", out.join("REPORT.md").display());
    Ok(ExitCode::SUCCESS)
}

//! `eventpro paper-figures`: every experiment of the paper's evaluation, trials in parallel,
//! unchanged trials skipped, then the report; `eventpro report`: the report alone.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use anyhow::Context;
use std::collections::BTreeSet;

use eventpro_graph::compose::{Composed, Trial, compose, trials};
use eventpro_graph::run::{host_description, load, plan, resolved_text, rfc3339, run_trial};
use eventpro_graph::runtime::Progress;
use eventpro_graph::shard::Shard;
use eventpro_reports::manifest::MANIFEST_FILE;
use eventpro_reports::{ExpectedTrial, Manifest, RunSet};
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;

/// Which trials of the paper's evaluation to run: the graphs under
/// `<experiments>/<profile>/` replace those of the same name where present.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Profile {
    /// Few trials, short recordings: a smoke test of every figure (minutes).
    Quick,
    /// The graphs as they are: 2-3 seeds per point.
    Full,
    /// The paper's sample sizes: 100 repeats per condition (N = 100 in its RMAE), for a
    /// cluster (`--shard`).
    Paper,
}

impl Profile {
    pub fn name(self) -> &'static str {
        match self {
            Profile::Quick => "quick",
            Profile::Full => "full",
            Profile::Paper => "paper",
        }
    }

    fn default_out(self) -> PathBuf {
        PathBuf::from(match self {
            Profile::Full => "reports/out".to_string(),
            p => format!("reports/out-{}", p.name()),
        })
    }
}

pub struct PaperArgs<'a> {
    pub experiments: &'a Path,
    pub profile: Profile,
    pub shard: Shard,
    pub out: Option<&'a Path>,
    pub jobs: Option<usize>,
    pub quiet: bool,
    /// Train the trajectory models the profile needs, then stop.
    pub models_only: bool,
    /// List the trials per graph and shard, run nothing.
    pub dry_run: bool,
}

/// The graph files to run: `experiments/*.yaml`, each replaced by the file of the same
/// name under `experiments/<profile>/` where there is one.
fn graph_files(dir: &Path, profile: Profile) -> anyhow::Result<Vec<PathBuf>> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("{}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "yaml"))
        .collect();
    files.sort();
    Ok(files
        .into_iter()
        .map(|f| {
            let alt = dir.join(profile.name()).join(f.file_name().unwrap_or_default());
            if profile != Profile::Full && alt.exists() { alt } else { f }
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
fn models(profile: Profile) -> Vec<(&'static str, super::train_lstm::TrainArgs<'static>)> {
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
        commands: super::train_lstm::CommandSource::Inferred,
        out: Path::new(""),
        code_key: None,
        quiet: true,
    };
    if profile == Profile::Quick { vec![("delivery_hex_quick", args(4, 2, 32, 4))] } else { vec![("delivery_hex", args(24, 6, 64, 15))] }
}

/// Trains each model the profile needs unless `<models>/<name>/lstm.json` was trained by
/// this very executable; returns a key of the models' contents for the trials' keys.
fn ensure_models(root: &Path, profile: Profile, code: u64, quiet: bool) -> anyhow::Result<u64> {
    let mut key = code;
    for (name, mut args) in models(profile) {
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
    let profile_out = a.out.map(Path::to_path_buf).unwrap_or_else(|| a.profile.default_out());
    // Each shard its own tree; an explicit --out is taken as the shard's own.
    let out = if a.shard.is_whole() || a.out.is_some() { profile_out.clone() } else { profile_out.join(a.shard.dir_name()) };
    let runs = out.join("runs");
    if a.dry_run {
        // Expanded only: validating would need the trajectory models trained.
        let mut work: Vec<Work> = Vec::new();
        for file in graph_files(a.experiments, a.profile)? {
            let composed = compose(&file, &[]).map_err(super::InvalidGraph)?;
            let graph = composed.doc.get("name").and_then(|n| n.as_str()).unwrap_or("?").to_string();
            let composed = std::sync::Arc::new(composed);
            work.extend(trials(&composed).map_err(super::InvalidGraph)?.into_iter().map(|t| (composed.clone(), t, graph.clone())));
        }
        print_trial_counts(&work, a.profile, a.shard);
        return Ok(ExitCode::SUCCESS);
    }
    // The code half of each trial's key: this very executable (and the models it trained).
    let exe = std::env::current_exe().context("locating the eventpro executable")?;
    let code = fnv(FNV_START, &std::fs::read(&exe).with_context(|| format!("{}", exe.display()))?);
    let code = ensure_models(&a.experiments.join("../../models"), a.profile, code, a.quiet)?;
    if a.models_only {
        println!("models for profile {} are trained", a.profile.name());
        return Ok(ExitCode::SUCCESS);
    }
    // Every trial, validated before any runs (all problems at once), with what it owes.
    let mut work: Vec<Work> = Vec::new();
    let mut expected: Vec<ExpectedTrial> = Vec::new();
    for file in graph_files(a.experiments, a.profile)? {
        let e = load(&file, &[], registry).map_err(super::InvalidGraph)?;
        let composed = std::sync::Arc::new(e.composed);
        for trial in e.trials {
            let plan = plan(&composed, &trial, registry).map_err(super::InvalidGraph)?;
            expected.push(ExpectedTrial {
                graph: plan.spec.name.clone(),
                trial: trial.name.clone(),
                key: format!("{:016x}", fnv(code, resolved_text(&composed, &trial, &plan, &build).as_bytes())),
                shard: Shard::of(work.len(), a.shard.count),
            });
            work.push((composed.clone(), trial, plan.spec.name));
        }
    }
    // Written before any trial runs: a shard that dies still says what it owed.
    std::fs::create_dir_all(&out).with_context(|| format!("cannot create {}", out.display()))?;
    Manifest {
        profile: a.profile.name().into(),
        shard: a.shard,
        git_revision: build.git_revision.clone(),
        experiments: a.experiments.display().to_string(),
        created: rfc3339(std::time::SystemTime::now()),
        trials: expected.clone(),
    }
    .write(&out.join(MANIFEST_FILE))?;
    let mine: Vec<(&Work, &ExpectedTrial)> = work.iter().zip(&expected).filter(|(_, e)| e.shard == a.shard.index).collect();
    let bar = if a.quiet { ProgressBar::hidden() } else { ProgressBar::new(mine.len() as u64) };
    bar.set_style(ProgressStyle::with_template("{prefix:>8} [{bar:30}] {pos}/{len} trials, {elapsed} {msg}")?.progress_chars("=> "));
    bar.set_prefix(if a.shard.is_whole() { "paper".to_string() } else { format!("shard {}", a.shard) });
    let ran = AtomicUsize::new(0);
    let pool = rayon::ThreadPoolBuilder::new().num_threads(a.jobs.unwrap_or(0)).build()?;
    let outcomes: Vec<(String, Outcome)> = pool.install(|| {
        mine.par_iter()
            .map(|((composed, trial, _), e)| {
                let label = format!("{}/{}", e.graph, trial.name);
                let outcome = run_one(composed, trial, &runs, &e.key, &build);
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
    if eventpro_graph::runtime::stop_flag().load(Ordering::Relaxed) {
        eprintln!("interrupted: trials cut short say `interrupted` in their provenance and run again next time; no report");
        return Ok(ExitCode::from(130));
    }
    let run_wall = started.elapsed().as_secs_f64();
    let skipped = outcomes.iter().filter(|o| matches!(o.1, Outcome::Skipped)).count();
    let failed: Vec<&(String, Outcome)> = outcomes.iter().filter(|o| matches!(o.1, Outcome::Failed(_))).collect();
    for (label, o) in &failed {
        if let Outcome::Failed(msg) = o {
            eprintln!("error: trial {label}: {msg}");
        }
    }
    let shard_text = if a.shard.is_whole() { String::new() } else { format!("shard {} of {} trials: ", a.shard, expected.len()) };
    println!(
        "{shard_text}{} trials: {} run, {skipped} unchanged (skipped), {} failed, in {run_wall:.1} s",
        outcomes.len(),
        ran.load(Ordering::Relaxed),
        failed.len()
    );
    if !a.shard.is_whole() {
        println!("runs: {}", runs.display());
        println!(
            "when every shard is done: eventpro report {}/shard-*-of-{} --out {}",
            profile_out.display(),
            a.shard.count,
            profile_out.display()
        );
        return Ok(if failed.is_empty() { ExitCode::SUCCESS } else { ExitCode::FAILURE });
    }
    let ctx = report_context(a.profile.name(), Some(run_wall));
    let figures = eventpro_reports::build_report(&RunSet::open(std::slice::from_ref(&out))?, &out, &ctx)?;
    for f in &figures {
        println!("figure {}: {} (data {})", f.name, f.png.display(), f.csv.display());
    }
    println!("report: {}", out.join("REPORT.md").display());
    Ok(if failed.is_empty() { ExitCode::SUCCESS } else { ExitCode::FAILURE })
}

/// A trial to run: its composed graph file, the trial, the graph's name.
type Work = (std::sync::Arc<Composed>, Trial, String);

/// `--dry-run`: the trials each graph expands to, and how a shard count deals them out.
fn print_trial_counts(work: &[Work], profile: Profile, shard: Shard) {
    let mut per_graph: Vec<(String, String, usize, usize)> = Vec::new();
    for (position, (composed, _, graph)) in work.iter().enumerate() {
        let owned = usize::from(shard.owns(position));
        match per_graph.last_mut() {
            Some(last) if &last.0 == graph => {
                last.2 += 1;
                last.3 += owned;
            }
            _ => per_graph.push((graph.clone(), composed.file.display().to_string(), 1, owned)),
        }
    }
    println!("profile {}: {} trials", profile.name(), work.len());
    for (graph, file, n, owned) in &per_graph {
        let mine = if shard.is_whole() { String::new() } else { format!(", {owned} in shard {shard}") };
        println!("  {graph}: {n} trials{mine} ({file})");
    }
}

/// Runs one trial unless its directory holds a complete run with the same key.
fn run_one(composed: &Composed, trial: &Trial, runs: &Path, key: &str, build: &eventpro_graph::run::BuildInfo) -> Outcome {
    let plan = match plan(composed, trial, eventpro_operators::registry()) {
        Ok(p) => p,
        Err(d) => return Outcome::Failed(d.to_string()),
    };
    let dir = runs.join(&plan.spec.name).join(&trial.name);
    let complete = std::fs::read_to_string(dir.join("provenance.json")).is_ok_and(|p| p.contains("\"status\": \"complete\""));
    if complete && std::fs::read_to_string(dir.join("trial.key")).is_ok_and(|k| k.trim() == key) {
        return Outcome::Skipped;
    }
    match run_trial(composed, trial, plan, runs, build, &Progress::default()) {
        Ok(run) if run.outcome.complete() => match std::fs::write(run.dir.join("trial.key"), key) {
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

/// `eventpro report TREES... --out DIR`: figures and REPORT.md from existing runs, merged
/// from several run trees (the shards of a cluster run); a literal pattern (`out/shard-*`)
/// is expanded here, for shells and job specs that do not.
pub fn report(trees: &[PathBuf], out: &Path) -> anyhow::Result<ExitCode> {
    let mut dirs = Vec::new();
    for tree in trees {
        let text = tree.to_string_lossy();
        if text.contains(['*', '?', '[']) {
            let matched: Vec<PathBuf> = glob::glob(&text).with_context(|| format!("pattern `{text}`"))?.filter_map(Result::ok).collect();
            if matched.is_empty() {
                anyhow::bail!("`{text}` matches no run tree");
            }
            dirs.extend(matched);
        } else {
            dirs.push(tree.clone());
        }
    }
    let set = RunSet::open(&dirs)?;
    let profiles: BTreeSet<&str> = set.manifests.iter().map(|(_, m)| m.profile.as_str()).collect();
    let profile = if profiles.is_empty() { "existing runs".to_string() } else { profiles.into_iter().collect::<Vec<_>>().join(" + ") };
    let figures = eventpro_reports::build_report(&set, out, &report_context(&profile, None))?;
    if figures.is_empty() {
        anyhow::bail!(
            "{}: no runs of fig14_overall, fig15_robustness, fig16_commands, fig17_localization or fig18_conditions (expected <runs>/<graph name>/<trial>/)",
            dirs.iter().map(|d| d.display().to_string()).collect::<Vec<_>>().join(", ")
        );
    }
    for f in &figures {
        println!("figure {}: {}", f.name, f.png.display());
    }
    let expected = set.expected_count().map(|e| format!(" of {e} expected")).unwrap_or_default();
    println!("trials: {} from {} run tree(s){expected}, {} missing", set.present_count(), dirs.len(), set.missing.len());
    println!("report: {}", out.join("REPORT.md").display());
    Ok(ExitCode::SUCCESS)
}

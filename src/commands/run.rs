use std::path::Path;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::Duration;

use anyhow::Context;
use eventpro_graph::run::{load, plan, run_trial, runs_root};
use eventpro_graph::runtime::Progress;
use eventpro_graph::shard::Shard;
use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};

/// Runs the trials of `graph` (those of `shard` only: positions `I, I+N, ...` of the expanded
/// list, into `<root>/shard-I-of-N/`).
pub fn run(graph: &Path, sets: &[String], out: Option<&Path>, shard: Shard, quiet: bool) -> anyhow::Result<ExitCode> {
    let sets = super::parse_sets(sets)?;
    let registry = eventpro_operators::registry();
    let mut experiment = load(graph, &sets, registry).map_err(super::InvalidGraph)?;
    let total = experiment.trials.len();
    experiment.trials = experiment.trials.into_iter().enumerate().filter(|(i, _)| shard.owns(*i)).map(|(_, t)| t).collect();
    if !shard.is_whole() && !quiet {
        println!("shard {shard}: {} of {total} trials", experiment.trials.len());
    }
    let build = super::build_info();
    let bars = MultiProgress::with_draw_target(if quiet { ProgressDrawTarget::hidden() } else { ProgressDrawTarget::stderr() });
    let trials_bar = bars.add(ProgressBar::new(experiment.trials.len() as u64));
    trials_bar.set_style(ProgressStyle::with_template("{prefix:>8} [{bar:30}] {pos}/{len} trials {msg}")?.progress_chars("=> "));
    trials_bar.set_prefix("trials");
    let events_bar = bars.add(ProgressBar::new_spinner());
    events_bar.set_style(ProgressStyle::with_template("{prefix:>8} {spinner} {msg}")?);
    events_bar.set_prefix("events");

    let mut failed = 0;
    let mut dirs = Vec::new();
    for trial in &experiment.trials {
        trials_bar.set_message(trial.name.clone());
        let plan = plan(&experiment.composed, trial, registry).map_err(super::InvalidGraph)?;
        let root = runs_root(&plan, out);
        let root = if shard.is_whole() { root } else { root.join(shard.dir_name()) };
        let progress = Arc::new(Progress::default());
        let done = Arc::new(std::sync::atomic::AtomicBool::new(false));
        let ticker = {
            let (progress, done, bar) = (progress.clone(), done.clone(), events_bar.clone());
            std::thread::spawn(move || {
                while !done.load(Ordering::Relaxed) {
                    let n = progress.source_items.load(Ordering::Relaxed);
                    let t = progress.sensor_elapsed_us.load(Ordering::Relaxed) as f64 * 1e-6;
                    bar.set_message(format!("{n} events, {t:.3} s of sensor time"));
                    bar.tick();
                    // Parked, not slept: the trial's end wakes it (a sleep made every trial
                    // last to the next tick, up to 100 ms of wall time each).
                    std::thread::park_timeout(Duration::from_millis(100));
                }
            })
        };
        let result = run_trial(&experiment.composed, trial, plan, &root, &build, &progress);
        done.store(true, Ordering::Relaxed);
        ticker.thread().unpark();
        let _ = ticker.join();
        let run = result.with_context(|| format!("trial `{}`", trial.name))?;
        trials_bar.inc(1);
        let events = progress.source_items.load(Ordering::Relaxed);
        let rate = events as f64 / run.outcome.wall.as_secs_f64().max(1e-9);
        if run.outcome.interrupted {
            // Later trials are not started; the last line stays the run directory.
            trials_bar.finish_and_clear();
            events_bar.finish_and_clear();
            eprintln!("interrupted {}: sinks wrote what they had; provenance says `interrupted`", run.dir.display());
            println!("{}", run.dir.display());
            return Ok(ExitCode::from(130));
        }
        if run.outcome.complete() {
            bars.println(format!(
                "done {}: {events} events in {:.2} s ({:.1} M events/s)",
                run.dir.display(),
                run.outcome.wall.as_secs_f64(),
                rate / 1e6
            ))?;
        } else {
            failed += 1;
            bars.suspend(|| {
                for f in &run.outcome.failures {
                    eprintln!("error: trial `{}`: {f}", trial.name);
                }
                eprintln!("incomplete {}: sinks flushed what they had", run.dir.display());
            });
        }
        dirs.push(run.dir);
    }
    trials_bar.finish_and_clear();
    events_bar.finish_and_clear();
    // What each run wrote (unless quiet), then its directory: the last line stays the directory.
    for d in &dirs {
        if !quiet {
            for line in super::summary::run_summary(d)? {
                println!("  {line}");
            }
        }
        println!("{}", d.display());
    }
    if failed > 0 {
        eprintln!("{failed} of {} trial(s) failed", dirs.len());
        return Ok(ExitCode::FAILURE);
    }
    Ok(ExitCode::SUCCESS)
}

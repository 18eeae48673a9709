use std::path::Path;
use std::process::ExitCode;

use anyhow::Context;
use eventpro_graph::run::{load, plan, run_trial};
use eventpro_graph::runtime::Progress;
use eventpro_graph::yaml::Yaml;

/// The rate controller's default with cmax about the disc's centre, M events/s
/// (docs/decisions.md, 2026-12-23): its batches are density-sampled to a few thousand events
/// anyway. The baselines read every event, as their papers do, and an axis of our own
/// (`fit`, `search`, `refine`) is found on fixed batches of every event.
pub const CMAX_MAX_RATE_MEV_S: f64 = 8.0;

/// `--min-span-turns`' default with one blade (docs/decisions.md, 2026-12-23): on the 28
/// one-blade rows of the randomized matrix (seeds 1-10) 5 ms batches alone gave 1.86 % RMAE
/// on average, windows of two turns 0.14 % (26 rows at or below 0.1 %); three turns smear a
/// rippling speed more (a row at 1.6 % ripple: 0.09 -> 0.27 %).
pub const ONE_BLADE_SPAN_TURNS: f64 = 2.0;

/// `--min-span-turns`' default with two blades: one blade period (docs/decisions.md,
/// 2026-12-24). A disc seen a few degrees off frontal is taken as a circle (the segmentation
/// cannot tell its axis ratio from the fired area's noise below `min_tilt_deg`), and about
/// a circle an ellipse's angle runs fast and slow twice a turn: a batch over part of a blade
/// period is biased by the part it saw, which two blades 180° apart share, and a window of
/// at least a blade period averages it out. With three or more blades the blades' own
/// spacing cancels that second harmonic.
pub const TWO_BLADE_SPAN_TURNS: f64 = 0.5;

/// The bundles a batch may take while the tracked speed is steady (with a rim travel).
const STEADY_MAX_BUNDLES: u32 = 40;

/// `--max-span-ms`' default with two blades: the batcher's longest batch (with a rim travel
/// `STEADY_MAX_BUNDLES` bundles, 20 ms; without, its `max_bundles`, 4 ms). A window longer
/// than the batcher lets a batch grow smears a speed that changes (a 1,041 RPM rotor
/// rippling 1.6 % at 10 Hz: 0.09 -> 0.40 % with 48 ms windows); a slower two-blade rotor's
/// windows stop short of a blade period (the run's warnings say so).
fn two_blade_max_span_ms(a: &EstimateArgs) -> f64 {
    let batcher = eventpro_operators::batch::adaptive::BatchParams::default();
    let bundles = if a.min_rim_travel_px > 0.0 { a.max_bundles.max(STEADY_MAX_BUNDLES) } else { batcher.max_bundles };
    bundles as f64 * batcher.bundle_us as f64 / 1e3
}

/// The graph `eventpro estimate` runs, committed where users can copy and edit it.
const TEMPLATE: &str = include_str!("../../experiments/examples/estimate.yaml");

pub struct EstimateArgs<'a> {
    pub file: &'a Path,
    pub propellers: eventpro_operators::segment::count::PropellerCount,
    pub blades: u32,
    pub method: &'a str,
    /// RPM, checked: 0 < min < max.
    pub rpm_range: (f64, f64),
    pub min_interval_ms: f64,
    /// `disc`, `fit`, `search` or `refine`; `None`: `fit` for one blade, else `disc`.
    pub centre: Option<&'a str>,
    /// cmax's `min_span_turns`; `None`: [`ONE_BLADE_SPAN_TURNS`] for one blade,
    /// [`TWO_BLADE_SPAN_TURNS`] for two about the disc's centre, else 0.
    pub min_span_turns: Option<f64>,
    /// cmax's `max_span_us`, in ms; `None`: the batcher's longest batch for two blades about
    /// the disc's centre, else the operator's default.
    pub max_span_ms: Option<f64>,
    pub min_events: u32,
    /// The batcher's `min_rim_travel_px` about the segmentation's centre.
    pub min_rim_travel_px: f64,
    /// The batcher's `max_bundles` (β) with a rim travel.
    pub max_bundles: u32,
    /// The batcher's `sample_events_per_radius_px` with a rim travel.
    pub events_per_radius_px: f64,
    /// `metrics.speed_error`'s `truth_at`: `batch_end` or `batch_mean`.
    pub truth_at: &'a str,
    /// `filter.heatmap`'s `max_rate_mev_s` (0: every event); `None`: [`CMAX_MAX_RATE_MEV_S`]
    /// with cmax about the disc's centre, else 0.
    pub max_rate_mev_s: Option<f64>,
    pub out: Option<&'a Path>,
    pub seed: u64,
}

/// Runs the built-in Count Every Rotation graph on a recording and summarises the speeds.
pub fn estimate(a: &EstimateArgs) -> anyhow::Result<ExitCode> {
    let (lo, hi) = a.rpm_range;
    if !(0.0..=1000.0).contains(&a.min_interval_ms) {
        anyhow::bail!("--min-interval-ms {}: expected 0 to 1000", a.min_interval_ms);
    }
    let file = a.file.canonicalize().with_context(|| format!("cannot read {}", a.file.display()))?;
    let stem = file.file_stem().and_then(|s| s.to_str()).unwrap_or("recording").to_string();
    let root = a.out.map_or_else(|| Path::new("runs").join(format!("estimate-{stem}")), Path::to_path_buf);
    std::fs::create_dir_all(&root).with_context(|| format!("cannot create {}", root.display()))?;
    // A truth table beside the recording (as `eventpro sim` writes it) scores the estimates
    // and goes into the recording's view.
    let truth = ["parquet", "csv"].iter().map(|ext| file.with_file_name(format!("{stem}.truth.{ext}"))).find(|p| p.is_file());
    let quoted = |p: &Path| format!("\"{}\"", p.display().to_string().replace('"', "\\\""));
    let range = format!("[{lo}, {hi}]");
    let mut sets: Vec<(String, String)> = vec![
        ("cam.path".into(), quoted(&file)),
        ("seed".into(), a.seed.to_string()),
        ("seg.propellers".into(), a.propellers.to_string()),
        ("batch.rpm_range".into(), range.clone()),
    ];
    if let Some(t) = &truth {
        sets.push(("truth.path".into(), quoted(t)));
        if a.truth_at != "batch_end" {
            sets.push(("score.truth_at".into(), a.truth_at.into()));
        }
    }
    // The estimator: ours on adaptive, sampled batches; the baselines on every event in
    // fixed slices (0.5 ms for Ev-Tach's registration), without the warped-image port.
    let baseline = |op: &str, slice_us: u32| {
        vec![
            ("speed.op".to_string(), op.to_string()),
            ("speed.params".into(), format!("{{ blades: {} }}", a.blades)),
            ("batch.mode".into(), "fixed_time".into()),
            ("batch.batch_us".into(), slice_us.to_string()),
            ("batch.sample_events".into(), "0".into()),
            (
                "viz.inputs".into(),
                "{ events: cam.events, segments: seg.propeller_events, estimates: speed.estimates, truth: truth.truth }".into(),
            ),
        ]
    };
    // One blade (a marker, a single blade) is not a symmetric disc: cmax fits its axis.
    let centre = a.centre.unwrap_or(if a.blades == 1 { "fit" } else { "disc" });
    // Thinned only where CMax samples its batches anyway: about the disc's centre.
    let sampled = a.method == "cmax" && centre == "disc";
    let cap = a.max_rate_mev_s.unwrap_or(if sampled { CMAX_MAX_RATE_MEV_S } else { 0.0 });
    sets.push(("filter.max_rate_mev_s".into(), cap.to_string()));
    match a.method {
        "cmax" => {
            sets.extend([
                ("speed.blades".to_string(), a.blades.to_string()),
                ("speed.centre".into(), centre.into()),
                ("speed.rpm_range".into(), range.clone()),
                ("speed.min_interval_us".into(), ((a.min_interval_ms * 1e3).round() as i64).to_string()),
                ("speed.min_events".into(), a.min_events.to_string()),
            ]);
            // Two blades' windows of a blade period: only about the disc's own centre, where
            // its shape is taken as the segmentation fits it (an axis of our own is warped
            // in the sensor's frame, unmeasured with these windows).
            let two_blade_disc = a.blades == 2 && centre == "disc";
            let span_turns = a.min_span_turns.unwrap_or(match a.blades {
                1 => ONE_BLADE_SPAN_TURNS,
                2 if two_blade_disc => TWO_BLADE_SPAN_TURNS,
                _ => 0.0,
            });
            sets.push(("speed.min_span_turns".into(), span_turns.to_string()));
            if let Some(ms) = a.max_span_ms.or(two_blade_disc.then(|| two_blade_max_span_ms(a))) {
                sets.push(("speed.max_span_us".into(), ((ms * 1e3).round() as i64).to_string()));
            }
            // An orbit's fitted axis: the narrower bracket (the param's doc says why); set
            // both ways, over the template's (the spinner's, `fit`).
            let bracket = if centre == "fit" { 1.0 } else { eventpro_cer::CmaxParams::default().tracked_bracket_steps };
            sets.push(("speed.tracked_bracket_steps".into(), bracket.to_string()));
            if two_blade_disc {
                // Density-sampled batches: a window of as many events as its newest batch.
                sets.push(("speed.span_events_of_newest_batch".into(), "true".into()));
            }
            // The template batches for an axis of our own (fixed 5 ms, every event: see its
            // comment); about the segmentation's centre, the paper's adaptive, sampled batches.
            if centre == "disc" {
                // A rim travel after a 40-bundle warm-up, β from the flag (the paper's 8 by
                // default), and a sample that grows with the disc (docs/decisions.md).
                let rim = a.min_rim_travel_px;
                let travel = if rim > 0.0 {
                    format!(
                        ", min_rim_travel_px: {rim}, max_bundles: {}, steady_max_bundles: {STEADY_MAX_BUNDLES}, warm_up_bundles: 40, sample_events_per_radius_px: {}",
                        a.max_bundles, a.events_per_radius_px
                    )
                } else {
                    String::new()
                };
                sets.push(("batch.params".into(), format!("{{ rpm_range: {range}{travel} }}")));
            }
        }
        "evtach" => sets.extend(baseline("baseline.evtach", 500)),
        "eeppr" => sets.extend(baseline("baseline.eeppr", 1000)),
        other => anyhow::bail!("--method `{other}`: expected cmax, evtach or eeppr"),
    }
    // The committed template (experiments/examples/estimate.yaml), its sets applied on load
    // and listed after it (the run's graph.resolved.yaml holds the result).
    let graph = root.join("estimate.yaml");
    let mut text = TEMPLATE.to_string();
    text.push_str(&format!(
        "# eventpro estimate applied, as `--set`: {}\n",
        sets.iter().map(|(k, v)| format!("{k}={v}")).collect::<Vec<_>>().join(" ")
    ));
    std::fs::write(&graph, text)?;
    let sets: Vec<(String, Yaml)> = sets
        .into_iter()
        .map(|(k, v)| Ok((k.clone(), Yaml::parse_value(&v, &format!("eventpro estimate ({k})"))?)))
        .collect::<anyhow::Result<_>>()?;
    let registry = eventpro_operators::registry();
    let e = load(&graph, &sets, registry).map_err(super::InvalidGraph)?;
    let trial = &e.trials[0];
    let p = plan(&e.composed, trial, registry).map_err(super::InvalidGraph)?;
    let run = run_trial(&e.composed, trial, p, &root, &super::build_info(), &Progress::default())?;
    super::report_problems(&run.outcome);
    let table = run.dir.join("tables/speed_estimates.parquet");
    if !table.is_file() && !run.outcome.complete() {
        return Ok(ExitCode::FAILURE); // the failures above say why
    }
    let df = eventpro_graph::table::read_parquet(&table)?;
    summarise(&df)?;
    println!("{}", run.dir.display());
    Ok(if run.outcome.complete() { ExitCode::SUCCESS } else { ExitCode::FAILURE })
}

/// Prints each propeller's summary (estimates, speed, truth and RMAE when known, CPU), then
/// its speed over time (about 10 rows, seconds from the first estimate) and direction.
fn summarise(df: &polars::prelude::DataFrame) -> anyhow::Result<()> {
    let prop = df.column("propeller")?.as_materialized_series().u32()?.clone();
    let t = df.column("t_us")?.as_materialized_series().i64()?.clone();
    let rpm = df.column("rpm")?.as_materialized_series().f64()?.clone();
    let dir = df.column("direction")?.as_materialized_series().i8()?.clone();
    let mut by: std::collections::BTreeMap<u32, Vec<(i64, f64, i8)>> = Default::default();
    for i in 0..df.height() {
        if let (Some(p), Some(t), Some(r), Some(d)) = (prop.get(i), t.get(i), rpm.get(i), dir.get(i)) {
            by.entry(p).or_default().push((t, r, d));
        }
    }
    if by.is_empty() {
        println!("no speed estimates (too few events in the rotor region?)");
    }
    for line in super::summary::speed_lines(df)? {
        println!("{line}");
    }
    let t0 = by.values().flat_map(|r| r.first()).map(|r| r.0).min().unwrap_or(0);
    for (p, rows) in &by {
        let dirs: i32 = rows.iter().map(|r| r.2 as i32).sum();
        let direction = match dirs.signum() {
            1 => "+1",
            -1 => "-1",
            _ => "unknown",
        };
        println!("propeller {p}, direction {direction}, over time:");
        let step = rows.len().div_ceil(10).max(1);
        for r in rows.iter().step_by(step) {
            println!("  t = {:>9.4} s  {:>9.1} RPM", (r.0 - t0) as f64 * 1e-6, r.1);
        }
    }
    Ok(())
}

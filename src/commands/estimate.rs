use std::path::Path;
use std::process::ExitCode;

use anyhow::Context;
use eventpro_graph::run::{load, plan, run_trial};
use eventpro_graph::runtime::Progress;

pub struct EstimateArgs<'a> {
    pub file: &'a Path,
    pub propellers: u32,
    pub blades: u32,
    pub method: &'a str,
    pub rpm_range: &'a str,
    pub min_interval_ms: f64,
    pub out: Option<&'a Path>,
    pub seed: u64,
}

/// Runs the built-in Count Every Rotation graph on a recording and summarises the speeds.
pub fn estimate(a: &EstimateArgs) -> anyhow::Result<ExitCode> {
    // The estimator node and the batches it takes: ours adaptive and sampled, the baselines'
    // every event in fixed slices (0.5 ms for Ev-Tach's registration).
    let (speed_op, batch_params) = match a.method {
        "cmax" => ("cmax.rotation", String::new()),
        "evtach" => ("baseline.evtach", "mode: fixed_time, batch_us: 500, sample_events: 0, ".to_string()),
        "eeppr" => ("baseline.eeppr", "mode: fixed_time, batch_us: 1000, sample_events: 0, ".to_string()),
        other => anyhow::bail!("--method `{other}`: expected cmax, evtach or eeppr"),
    };
    let (lo, hi) = a
        .rpm_range
        .split_once(':')
        .and_then(|(l, h)| Some((l.trim().parse::<f64>().ok()?, h.trim().parse::<f64>().ok()?)))
        .filter(|(l, h)| l > &0.0 && h > l)
        .ok_or_else(|| anyhow::anyhow!("--rpm-range `{}`: expected A:B with 0 < A < B, e.g. 500:12000", a.rpm_range))?;
    if !(0.0..=1000.0).contains(&a.min_interval_ms) {
        anyhow::bail!("--min-interval-ms {}: expected 0 to 1000", a.min_interval_ms);
    }
    let interval = (a.min_interval_ms * 1e3).round() as i64;
    let file = a.file.canonicalize().with_context(|| format!("cannot read {}", a.file.display()))?;
    let stem = file.file_stem().and_then(|s| s.to_str()).unwrap_or("recording").to_string();
    let root = a.out.map_or_else(|| Path::new("runs").join(format!("estimate-{stem}")), Path::to_path_buf);
    std::fs::create_dir_all(&root).with_context(|| format!("cannot create {}", root.display()))?;
    let graph = root.join("estimate.yaml");
    // A truth table beside the recording (as `eventpro sim` writes it) scores the estimates
    // and goes into the recording's view.
    let truth = ["parquet", "csv"].iter().map(|ext| file.with_file_name(format!("{stem}.truth.{ext}"))).find(|p| p.is_file());
    let (truth_node, truth_input) = match &truth {
        Some(p) => (
            format!("\x20 - {{ id: truth, op: source.truth, params: {{ path: \"{}\" }} }}\n", p.display().to_string().replace('"', "\\\"")),
            ", truth: truth.truth",
        ),
        None => (String::new(), ""),
    };
    let images = if a.method == "cmax" { ", images: speed.images" } else { "" };
    let text = format!(
        "# Written by `eventpro estimate`: Count Every Rotation on {file}.\n\
         name: estimate\nseed: {seed}\npace: max\nnodes:\n\
         \x20 - {{ id: cam, op: source.file, params: {{ path: \"{file}\" }} }}\n\
         {truth_node}\
         \x20 - {{ id: filter, op: filter.heatmap, params: {{ {filter_params} }}, inputs: {{ events: cam.events }} }}\n\
         \x20 - {{ id: seg, op: segment.kmeans, params: {{ propellers: {k} }}, inputs: {{ events: filter.events }} }}\n\
         \x20 - {{ id: batch, op: batch.adaptive, params: {{ {batch_params}rpm_range: [{lo}, {hi}] }}, inputs: {{ events: seg.propeller_events }} }}\n\
         \x20 - {{ id: speed, op: {speed_op}, params: {{ blades: {n}{range} }}, inputs: {{ batches: batch.batches }} }}\n\
         \x20 - {{ id: score, op: metrics.speed_error, inputs: {{ estimates: speed.estimates{truth_input} }} }}\n\
         \x20 - {{ id: table, op: sink.table, params: {{ name: speed_estimates }}, inputs: {{ rows: score.rows }} }}\n\
         \x20 - {{ id: viz, op: sink.rerun, inputs: {{ events: cam.events, segments: seg.propeller_events, estimates: speed.estimates{images}{truth_input} }} }}\n",
        file = file.display().to_string().replace('"', "\\\""),
        seed = a.seed,
        k = a.propellers,
        n = a.blades,
        // Both polarities kept, whatever the method. The polarity test assumes a blade's two
        // edges both cross a cell within the filter's window, which holds for the paper's
        // propellers but not for what users bring: the baselines register whole swept
        // bands, a lone marker's leading and trailing edges are each of one polarity (the
        // spinner: median 1,070 against 1,126 RPM on 5 ms batches), and a slow wheel's bar
        // takes longer than the window to cross a cell (the test kept 1,350 of 137,177
        // events, none during the spin). On 16 randomized simulated scenes it changed no row
        // for the worse by more than 0.004 points and cut three misses (0.65 -> 0.26 %,
        // 10.6 -> 8.5 %, 16.9 -> 12.5 %).
        filter_params = "polarity_balance: 0.5",
        // One blade (a marker, a single blade) is not a symmetric disc: its axis is fitted.
        range = match (a.method, a.blades) {
            ("cmax", 1) => format!(", rpm_range: [{lo}, {hi}], centre: fit, min_interval_us: {interval}"),
            ("cmax", _) => format!(", rpm_range: [{lo}, {hi}], min_interval_us: {interval}"),
            _ => String::new(),
        },
    );
    std::fs::write(&graph, text)?;
    let registry = eventpro_operators::registry();
    let e = load(&graph, &[], registry).map_err(super::InvalidGraph)?;
    let trial = &e.trials[0];
    let p = plan(&e.composed, trial, registry).map_err(super::InvalidGraph)?;
    let run = run_trial(&e.composed, trial, p, &root, &super::build_info(), &Progress::default())?;
    for f in &run.outcome.failures {
        eprintln!("error: {f}");
    }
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

//! The Count Every Rotation pipeline end to end at `pace: max`, release build:
//! `cargo bench --bench pipeline`. Runs `experiments/cer/{indoor,drone}.yaml` (0.5 s of
//! simulated events each, Rerun sink reduced to one frame) and prints events/s through the
//! whole graph, the CMax node's per-batch latency (p50) and the RMAE against the truth.

use std::path::PathBuf;

use eventpro_graph::run::{BuildInfo, load, plan, run_trial};
use eventpro_graph::runtime::Progress;
use eventpro_graph::table::read_parquet;
use eventpro_graph::yaml::Yaml;

fn main() {
    let repo = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let out = std::env::temp_dir().join(format!("eventpro-bench-pipeline-{}", std::process::id()));
    let registry = eventpro_operators::registry();
    let build = BuildInfo { version: env!("CARGO_PKG_VERSION").into(), git_revision: "bench".into() };
    println!(
        "| graph | events | wall (s) | M events/s | cmax p50 per batch, wall (us) | cmax CPU per batch, mean (us) | estimates | RMAE (%) | busiest nodes (CPU s) |"
    );
    println!("|---|---:|---:|---:|---:|---:|---:|---:|---|");
    for graph in ["indoor", "drone"] {
        let path = repo.join(format!("experiments/cer/{graph}.yaml"));
        let sets = vec![("viz.max_frames".to_string(), Yaml::parse_value("1", "bench").expect("yaml"))];
        let e = load(&path, &sets, registry).unwrap_or_else(|d| panic!("{d}"));
        let p = plan(&e.composed, &e.trials[0], registry).unwrap_or_else(|d| panic!("{d}"));
        let run = run_trial(&e.composed, &e.trials[0], p, &out, &build, &Progress::default()).expect("run");
        let m = &run.outcome.metrics;
        let events = m.iter().find(|n| n.node == "cam").map_or(0, |n| n.items_out);
        let speed = m.iter().find(|n| n.node == "speed");
        let cmax = speed.and_then(|n| n.latency_quantile_us(0.5)).unwrap_or(f64::NAN);
        // Wall-clock latency includes waiting for a core (more busy threads than cores);
        // busy time per call is the CPU an estimate costs.
        let cmax_cpu = speed.map_or(f64::NAN, |n| n.busy.as_secs_f64() * 1e6 / n.messages_in.max(1) as f64);
        let mut busy: Vec<(f64, &str)> = m.iter().map(|n| (n.busy.as_secs_f64(), n.node.as_str())).collect();
        busy.sort_by(|a, b| b.0.total_cmp(&a.0));
        let busiest: Vec<String> = busy.iter().take(4).map(|(s, n)| format!("{n} {s:.2}")).collect();
        let df = read_parquet(&run.dir.join("tables/speed_estimates.parquet")).expect("table");
        let rel = df.column("rel_error").expect("rel_error").as_materialized_series().f64().expect("f64").clone();
        let errors: Vec<f64> = (0..rel.len()).filter_map(|i| rel.get(i)).collect();
        let rmae = 100.0 * errors.iter().sum::<f64>() / errors.len().max(1) as f64;
        let wall = run.outcome.wall.as_secs_f64();
        println!(
            "| {graph} | {events} | {wall:.2} | {:.2} | {cmax:.0} | {cmax_cpu:.0} | {} | {rmae:.3} | {} |",
            events as f64 / wall / 1e6,
            errors.len(),
            busiest.join(", ")
        );
    }
    let _ = std::fs::remove_dir_all(&out);
}

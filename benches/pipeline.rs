//! The Count Every Rotation pipeline end to end at `pace: max`, release build:
//! `cargo bench --bench pipeline`. Runs `experiments/cer/{indoor,drone}.yaml` (0.5 s of
//! simulated events each, Rerun sink reduced to one frame) and prints events/s through the
//! whole graph, the CMax node's per-batch latency (p50) and the RMAE against the truth.
//! Each graph runs twice: with the simulator as its source (which then costs CPU too), and
//! replaying the same scene from an EVT 3.0 recording (`source.file`), as a deployed
//! pipeline would read a camera; the drone replay also for 2 s (the sustained rate).
//! `cargo bench --bench pipeline -- drone file` runs only the rows whose label holds every word.

use std::path::PathBuf;

use eventpro_graph::run::{BuildInfo, load, plan, run_trial};
use eventpro_graph::runtime::Progress;
use eventpro_graph::table::read_parquet;
use eventpro_graph::yaml::{Key, Yaml, YamlKind};

fn main() {
    let repo = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let out = std::env::temp_dir().join(format!("eventpro-bench-pipeline-{}", std::process::id()));
    let registry = eventpro_operators::registry();
    let build = BuildInfo { version: env!("CARGO_PKG_VERSION").into(), git_revision: "bench".into() };
    println!(
        "| graph | events | wall (s) | M events/s | CPU, all nodes (s) | M events per CPU-s | cmax p50 per batch, wall (us) | cmax CPU per batch, p50 (us) | estimates | RMAE (%) | busiest nodes (CPU s) |"
    );
    println!("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|");
    std::fs::create_dir_all(&out).expect("temp dir");
    // `cargo bench --bench pipeline -- drone file`: only rows whose name holds every word.
    let words: Vec<String> = std::env::args().skip(1).filter(|a| !a.starts_with('-')).collect();
    // The last row replays 2 s: a sustained rate, where each rotor's one cold start (a
    // global speed scan, ~25 ms CPU) weighs a quarter as much as in the 0.5 s scenes.
    let rows =
        [("indoor", "sim", None), ("indoor", "file", None), ("drone", "sim", None), ("drone", "file", None), ("drone", "file", Some(2.0))];
    for (graph, source, seconds) in rows {
        let label = match seconds {
            Some(s) => format!("{graph} ({source}, {s} s)"),
            None => format!("{graph} ({source})"),
        };
        if !words.iter().all(|w| label.contains(w.as_str())) {
            continue;
        }
        let sim_graph = repo.join(format!("experiments/cer/{graph}.yaml"));
        let path = if source == "sim" { sim_graph } else { recorded_variant(&sim_graph, seconds, &out) };
        let sets =
            if source == "sim" { vec![("viz.max_frames".to_string(), Yaml::parse_value("1", "bench").expect("yaml"))] } else { Vec::new() };
        let e = load(&path, &sets, registry).unwrap_or_else(|d| panic!("{d}"));
        let p = plan(&e.composed, &e.trials[0], registry).unwrap_or_else(|d| panic!("{d}"));
        let run = run_trial(&e.composed, &e.trials[0], p, &out, &build, &Progress::default()).expect("run");
        let m = &run.outcome.metrics;
        let events = m.iter().find(|n| n.node == "cam").map_or(0, |n| n.items_out);
        let speed = m.iter().find(|n| n.node == "speed");
        let cmax = speed.and_then(|n| n.latency_quantile_us(0.5)).unwrap_or(f64::NAN);
        // Wall-clock latency includes waiting for a core (more busy threads than cores);
        // the thread's CPU time per batch is what an estimate costs.
        let cpu = |n: &eventpro_graph::runtime::NodeMetrics| n.cpu.unwrap_or(n.busy).as_secs_f64();
        let cmax_cpu = speed.and_then(|n| n.cpu_quantile_us(0.5)).unwrap_or(f64::NAN);
        let total_cpu: f64 = m.iter().map(cpu).sum();
        let mut busy: Vec<(f64, &str)> = m.iter().map(|n| (cpu(n), n.node.as_str())).collect();
        busy.sort_by(|a, b| b.0.total_cmp(&a.0));
        let busiest: Vec<String> = busy.iter().take(4).map(|(s, n)| format!("{n} {s:.2}")).collect();
        let df = read_parquet(&run.dir.join("tables/speed_estimates.parquet")).expect("table");
        // The recording has no truth beside it: every estimate is scored against its own
        // scene's constant truth speed.
        let errors: Vec<f64> = match df.column("rel_error") {
            Ok(c) => {
                let rel = c.as_materialized_series().f64().expect("f64").clone();
                (0..rel.len()).filter_map(|i| rel.get(i)).collect()
            }
            Err(_) => {
                let rpm = df.column("rpm").expect("rpm").as_materialized_series().f64().expect("f64").clone();
                (0..rpm.len()).filter_map(|i| rpm.get(i)).map(|r| (r - 3000.0).abs() / 3000.0).collect()
            }
        };
        let rmae = 100.0 * errors.iter().sum::<f64>() / errors.len().max(1) as f64;
        let wall = run.outcome.wall.as_secs_f64();
        println!(
            "| {label} | {events} | {wall:.2} | {:.2} | {total_cpu:.2} | {:.2} | {cmax:.0} | {cmax_cpu:.0} | {} | {rmae:.3} | {} |",
            events as f64 / wall / 1e6,
            events as f64 / total_cpu / 1e6,
            errors.len(),
            busiest.join(", ")
        );
    }
    let _ = std::fs::remove_dir_all(&out);
}

/// Records the graph's simulated scene to EVT 3.0 and writes a copy of the graph that reads
/// it with `source.file` (no truth, so no scoring and no viewer).
/// `seconds` overrides the scene's duration.
fn recorded_variant(graph: &std::path::Path, seconds: Option<f64>, dir: &std::path::Path) -> PathBuf {
    let text = std::fs::read_to_string(graph).expect("graph");
    let mut doc = Yaml::parse(&text, &graph.display().to_string()).expect("yaml");
    let nodes = doc.get("nodes").and_then(Yaml::as_seq).expect("nodes").to_vec();
    let id = |n: &Yaml| n.get("id").and_then(Yaml::as_str).unwrap_or_default().to_string();
    let cam = nodes.iter().find(|n| id(n) == "cam").expect("cam node");
    let mut params: eventpro_sim::SimParams = eventpro_graph::yaml::from_yaml(cam.get("params").expect("params")).expect("sim params");
    if let Some(s) = seconds {
        params.duration_s = s;
    }
    assert!(params.rpm_per_propeller.is_none() && params.rpm == 3000.0, "the replay row scores against 3000 RPM");
    let stem = graph.file_stem().and_then(|s| s.to_str()).unwrap_or("graph");
    let raw = dir.join(format!("{stem}_{}s.raw", params.duration_s));
    let mut sim = eventpro_sim::Simulator::new(params.resolved(|p| p.to_path_buf()).expect("valid"), 7).expect("simulator");
    let mut writer = eventpro_events::Evt3Writer::create(&raw, sim.sensor()).expect("create");
    let (mut ev, mut truth) = (eventpro_events::EventPacket::default(), Vec::new());
    while sim.step(&mut ev, &mut truth) {
        writer.write(&ev).expect("write");
        ev.clear();
        truth.clear();
    }
    writer.write(&ev).expect("write");
    writer.finish().expect("finish");
    let node = |text: &str| Yaml::parse_value(text, "bench").expect("node");
    let replaced: Vec<Yaml> = nodes
        .into_iter()
        .filter_map(|n| match id(&n).as_str() {
            "cam" => Some(node(&format!("{{ id: cam, op: source.file, params: {{ path: '{}' }} }}", raw.display()))),
            "table" => Some(node("{ id: table, op: sink.table, params: { name: speed_estimates }, inputs: { rows: speed.estimates } }")),
            "score" | "viz" => None,
            _ => Some(n),
        })
        .collect();
    doc.insert(
        Key { name: "nodes".into(), span: eventpro_graph::yaml::Span::unknown() },
        Yaml::new(YamlKind::Seq(replaced), eventpro_graph::yaml::Span::unknown()),
    );
    let path = dir.join(format!("{stem}_{}s_recorded.yaml", params.duration_s));
    std::fs::write(&path, doc.to_yaml_string()).expect("write graph");
    path
}

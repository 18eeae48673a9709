//! Whole runs: outputs, determinism, failure handling, duration limits.

use std::path::{Path, PathBuf};

use eventpro_events::{EventPacket, Evt3Writer, SensorSize};
use eventpro_graph::run::{BuildInfo, load, plan, run_trial};
use eventpro_graph::runtime::Progress;
use eventpro_graph::table::read_parquet;
use eventpro_graph::yaml::Yaml;

use crate::support::{fixtures, read_lines, repo, shared_data, temp_dir, verify_rrd};

fn build() -> BuildInfo {
    BuildInfo { version: "test".into(), git_revision: "test".into() }
}

fn set(k: &str, v: &str) -> (String, Yaml) {
    (k.to_string(), Yaml::parse_value(v, "--set").expect("yaml"))
}

/// Runs every trial of `graph` into `out`; returns the trial directories and completeness.
fn run_graph(graph: &Path, sets: &[(String, Yaml)], out: &Path) -> Vec<(PathBuf, bool)> {
    let registry = eventpro_operators::registry();
    let e = load(graph, sets, registry).unwrap_or_else(|d| panic!("{d}"));
    e.trials
        .iter()
        .map(|t| {
            let p = plan(&e.composed, t, registry).unwrap_or_else(|d| panic!("{d}"));
            let r = run_trial(&e.composed, t, p, out, &build(), &Progress::default()).expect("run dir");
            (r.dir, r.outcome.complete())
        })
        .collect()
}

/// Sum of a u64 column of a table, read from its Parquet file.
fn column_sum(csv: &Path, name: &str) -> u64 {
    let df = read_parquet(&csv.with_extension("parquet")).expect("parquet");
    let col = df.column(name).unwrap_or_else(|_| panic!("no column {name} in {}", csv.display()));
    let ca = col.as_materialized_series().u64().expect("u64 column").clone();
    (0..ca.len()).filter_map(|i| ca.get(i)).sum()
}

/// A u64 value of the metrics row of `node`.
fn metric(run: &Path, node: &str, name: &str) -> u64 {
    let df = read_parquet(&run.join("tables/metrics.parquet")).expect("metrics");
    let nodes = df.column("node").expect("node").as_materialized_series().str().expect("str").clone();
    let values = df.column(name).expect("column").as_materialized_series().u64().expect("u64").clone();
    let i = (0..nodes.len()).find(|&i| nodes.get(i) == Some(node)).unwrap_or_else(|| panic!("no node {node}"));
    values.get(i).expect("value")
}

#[test]
fn the_event_rate_example_runs_on_the_simulator_without_data() {
    let out = temp_dir("event-rate");
    let runs = run_graph(&repo().join("experiments/examples/event_rate.yaml"), &[], &out);
    let (dir, complete) = &runs[0];
    assert!(complete);
    assert_eq!(dir, &out.join("event_rate/default"));
    for f in ["tables/event_rate.parquet", "tables/truth.parquet", "tables/truth.csv", "tables/metrics.parquet", "logs/event_rate.rrd"] {
        assert!(dir.join(f).is_file(), "missing {f}");
    }
    // 0.2 s of truth at 1 ms, one propeller at 3000 RPM.
    let truth = read_parquet(&dir.join("tables/truth.parquet")).expect("truth");
    assert_eq!(truth.height(), 200);
    let events = column_sum(&dir.join("tables/event_rate.csv"), "events");
    assert_eq!(metric(dir, "rate", "items_in"), events);
    assert!(events > 1_000_000, "{events} events in 0.2 s");
    let prov: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("provenance.json")).expect("prov")).expect("json");
    assert_eq!(prov["data_sources"][0]["op"], "sim.propeller");
    assert_eq!(prov["data_sources"][0]["params"]["rpm"], 3000.0);
    verify_rrd(&dir.join("logs/event_rate.rrd"));
    if let Err(d) = load(&dir.join("graph.resolved.yaml"), &[], eventpro_operators::registry()) {
        panic!("resolved graph does not validate:\n{d}");
    }
}

#[test]
fn the_quickstart_prints_speeds_against_truth_and_what_it_wrote() {
    let out = temp_dir("quickstart");
    let o = crate::support::eventpro(&["run", "experiments/quickstart.yaml", "--out", out.to_str().unwrap()]);
    let said = String::from_utf8_lossy(&o.stdout).to_string();
    assert!(o.status.success(), "{said}");
    let rmae: f64 = said
        .lines()
        .find_map(|l| l.split("(truth 3000.0 RPM): RMAE ").nth(1)?.split(' ').next()?.parse().ok())
        .unwrap_or_else(|| panic!("no per-propeller RMAE in:\n{said}"));
    assert!(rmae < 0.2, "{said}");
    assert!(said.contains("CPU per estimate") && said.contains("tables: ") && said.contains("speed_estimates ("), "{said}");
    let rrd = out.join("quickstart/default/logs/quickstart.rrd");
    assert!(said.contains(&format!("(open: rerun {})", rrd.display())), "{said}");
    assert!(said.trim_end().ends_with("quickstart/default"), "the last line is the run directory:\n{said}");
    verify_rrd(&rrd);
}

/// The Rerun sink takes its inputs as they arrive: waiting for the estimates (a batch behind
/// the events) used to hold the event stream in its queues (594 messages on a quadrotor).
#[test]
fn the_rerun_sink_does_not_hold_the_event_stream_while_estimates_lag() {
    let graph = repo().join("experiments/quickstart.yaml");
    let short = [set("cam.duration_s", "0.1"), set("queue", "2")];
    let run = &run_graph(&graph, &short, &temp_dir("fan-in"))[0];
    assert!(run.1, "run incomplete");
    let (events, estimates) = (metric(&run.0, "cam", "messages_out"), metric(&run.0, "speed", "messages_out"));
    assert!(events > 50 && estimates > 0, "{events} event packets, {estimates} estimates");
    // Five inputs, each a queue of 2 and the one message being taken.
    let held = metric(&run.0, "viz", "queue_high_water");
    assert!(held <= 3, "the sink held {held} messages of one input");
    verify_rrd(&run.0.join("logs/quickstart.rrd"));
}

#[test]
fn simulated_runs_are_deterministic_and_seeded() {
    let graph = repo().join("experiments/examples/event_rate.yaml");
    let short = [set("cam.duration_s", "0.03"), set("viz.max_frames", "1")];
    let a = run_graph(&graph, &short, &temp_dir("sim-a"));
    let mut other = short.to_vec();
    other.extend([set("cam.packet_events", "1000"), set("queue", "1")]);
    let b = run_graph(&graph, &other, &temp_dir("sim-b"));
    for t in ["event_rate", "truth"] {
        let (pa, pb) = (a[0].0.join(format!("tables/{t}.parquet")), b[0].0.join(format!("tables/{t}.parquet")));
        assert_eq!(std::fs::read(&pa).expect("a"), std::fs::read(&pb).expect("b"), "{t} differs with packet size / queue");
    }
    let mut seeded = short.to_vec();
    seeded.push(set("seed", "2"));
    let c = run_graph(&graph, &seeded, &temp_dir("sim-c"));
    let (ra, rc) = (read_lines(&a[0].0.join("tables/event_rate.csv")), read_lines(&c[0].0.join("tables/event_rate.csv")));
    assert_ne!(ra, rc, "another seed gives other noise");
}

#[test]
fn spinner_recording_writes_event_rate_table_and_verified_rrd() {
    let Some(data) = shared_data() else {
        println!("SKIP: ../shared/data absent; the spinner example reads a real recording");
        return;
    };
    let out = temp_dir("spinner");
    let path = data.join("prophesee/spinner_gen3_evt2.raw");
    let runs = run_graph(&repo().join("experiments/examples/spinner.yaml"), &[set("cam.path", &path.display().to_string())], &out);
    assert_eq!(runs.len(), 1);
    let (dir, complete) = &runs[0];
    assert!(complete);
    assert_eq!(dir, &out.join("spinner/default"));
    for f in [
        "graph.resolved.yaml",
        "provenance.json",
        "tables/event_rate.parquet",
        "tables/event_rate.csv",
        "tables/metrics.parquet",
        "tables/metrics.csv",
        "logs/spinner.rrd",
    ] {
        assert!(dir.join(f).is_file(), "missing {f}");
    }
    // Every event of the recording is counted exactly once (manifest: 539481 events).
    assert_eq!(column_sum(&dir.join("tables/event_rate.csv"), "events"), 539_481);
    assert_eq!(column_sum(&dir.join("tables/event_rate.csv"), "on_events"), 367_855);
    let df = eventpro_graph::table::read_parquet(&dir.join("tables/event_rate.parquet")).expect("parquet");
    assert_eq!(df.height(), read_lines(&dir.join("tables/event_rate.csv")).len() - 1);
    let prov: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("provenance.json")).expect("prov")).expect("json");
    assert_eq!(prov["status"], "complete");
    assert_eq!(prov["seed"], 1);
    assert!(prov["data_sources"][0]["params"]["path"].as_str().is_some_and(|p| p.ends_with("spinner_gen3_evt2.raw")));
    // The resolved graph carries every default and re-validates where it lies.
    let resolved = std::fs::read_to_string(dir.join("graph.resolved.yaml")).expect("resolved");
    assert!(resolved.contains("packet_events: 8192") && resolved.contains("max_frames: 2000"), "{resolved}");
    if let Err(d) = load(&dir.join("graph.resolved.yaml"), &[], eventpro_operators::registry()) {
        panic!("resolved graph does not validate:\n{d}\n{resolved}");
    }
    let metrics = read_lines(&dir.join("tables/metrics.csv"));
    assert_eq!(metrics.len(), 5, "header + 4 nodes");
    assert_eq!(metric(dir, "cam", "items_out"), 539_481);
    assert_eq!(metric(dir, "rate", "items_in"), 539_481);
    assert_eq!(metric(dir, "viz", "items_in"), 539_481);
    assert_eq!(metric(dir, "rates", "items_in"), df.height() as u64);
    verify_rrd(&dir.join("logs/spinner.rrd"));
}

fn table_without_timing(path: &Path) -> Vec<String> {
    read_lines(path)
}

#[test]
fn same_graph_same_tables_whatever_queues_and_packets() {
    let graph = fixtures().join("valid-fan-out-fan-in.yaml");
    let a = run_graph(&graph, &[], &temp_dir("det-a"));
    let b = run_graph(&graph, &[set("queue", "64"), set("cam.packet_events", "1000")], &temp_dir("det-b"));
    let c = run_graph(&graph, &[set("queue", "1"), set("cam.packet_events", "1")], &temp_dir("det-c"));
    for runs in [&a, &b, &c] {
        assert!(runs[0].1, "run incomplete");
    }
    let ta = table_without_timing(&a[0].0.join("tables/event_rate.csv"));
    assert_eq!(column_sum(&a[0].0.join("tables/event_rate.csv"), "events"), 600, "the merge loses or duplicates nothing");
    assert_eq!(ta, table_without_timing(&b[0].0.join("tables/event_rate.csv")));
    assert_eq!(ta, table_without_timing(&c[0].0.join("tables/event_rate.csv")));
    let pa = std::fs::read(a[0].0.join("tables/event_rate_left.parquet")).expect("parquet");
    let pc = std::fs::read(c[0].0.join("tables/event_rate_left.parquet")).expect("parquet");
    assert_eq!(pa, pc, "parquet bytes identical");
    // Repeated runs of the same configuration too.
    for i in 0..3 {
        let r = run_graph(&graph, &[set("queue", "1")], &temp_dir(&format!("det-r{i}")));
        assert_eq!(ta, table_without_timing(&r[0].0.join("tables/event_rate.csv")));
    }
}

/// A recording whose last word is cut in half.
fn truncated_recording(dir: &Path) -> PathBuf {
    let path = dir.join("cut.raw");
    let mut w = Evt3Writer::create(&path, SensorSize { width: 64, height: 48 }).expect("create");
    let mut p = EventPacket::default();
    for i in 0..5000i64 {
        p.push(i * 10, (i % 64) as u16, (i % 48) as u16, (i % 2) as u8);
    }
    w.write(&p).expect("write");
    w.finish().expect("finish");
    let mut bytes = std::fs::read(&path).expect("read");
    bytes.push(0x20);
    std::fs::write(&path, &bytes).expect("write");
    path
}

#[test]
fn operator_error_stops_run_flushes_sinks_and_marks_incomplete() {
    let dir = temp_dir("fail");
    let rec = truncated_recording(&dir);
    let out = dir.join("runs");
    let o = crate::support::eventpro(&[
        "run",
        "tests/fixtures/valid-minimal.yaml",
        "--quiet",
        "--set",
        &format!("cam.path={}", rec.display()),
        "--set",
        "cam.packet_events=100",
        "--out",
        &out.display().to_string(),
    ]);
    let msg = crate::support::text(&o);
    assert!(!o.status.success(), "{msg}");
    assert!(msg.contains("node `cam` (source.file) failed"), "{msg}");
    assert!(msg.contains("cut.raw: byte"), "{msg}");
    assert!(msg.contains("truncated"), "{msg}");
    let run = out.join("minimal/default");
    let prov: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(run.join("provenance.json")).expect("prov")).expect("json");
    assert_eq!(prov["status"], "incomplete");
    assert_eq!(prov["failures"][0]["node"], "cam");
    // Sinks flushed what arrived before the failure.
    assert_eq!(column_sum(&run.join("tables/event_rate.csv"), "events"), 5000);
}

#[test]
fn duration_limit_cuts_sources() {
    let out = temp_dir("limit");
    let runs = run_graph(&fixtures().join("valid-extends.yaml"), &[], &out);
    // duration_s 0.05 from the first event at t=0: events at t < 50000 us, every 166 us.
    let expected = (0..600).filter(|i| i * 166 < 50_000).count() as u64;
    assert_eq!(column_sum(&runs[0].0.join("tables/event_rate.csv"), "events"), expected);
}

#[test]
fn sweep_writes_one_run_directory_per_trial() {
    let out = temp_dir("sweep");
    let runs = run_graph(&fixtures().join("valid-sweep.yaml"), &[], &out);
    assert_eq!(runs.len(), 6);
    for (dir, complete) in &runs {
        assert!(complete);
        assert_eq!(column_sum(&dir.join("tables/event_rate.csv"), "events"), 600);
        let df = read_parquet(&dir.join("tables/event_rate.parquet")).expect("parquet");
        assert_eq!(df.get_column_names()[0].as_str(), "trial");
        let trial = df.column("trial").expect("trial").as_materialized_series().str().expect("str").get(0).map(String::from);
        assert_eq!(trial.as_deref(), dir.file_name().and_then(|n| n.to_str()));
    }
    assert!(out.join("sweep/rate.window_us=2000,repeat=1/tables/event_rate.parquet").is_file());
}

const PANIC_PORTS: &[eventpro_graph::PortSpec] =
    &[eventpro_graph::PortSpec::new("events", eventpro_graph::PortType::EventPacket, "events")];

/// A transform that panics on its second message.
struct Panicker(u32);

impl eventpro_graph::Operator for Panicker {
    fn process(
        &mut self,
        _port: usize,
        msg: &eventpro_graph::Message,
        out: &mut eventpro_graph::Outputs,
    ) -> Result<(), eventpro_graph::OpError> {
        self.0 += 1;
        assert!(self.0 < 2, "boom on message {}", self.0);
        out.emit(0, msg.clone());
        Ok(())
    }
}

impl eventpro_graph::OperatorFactory for Panicker {
    type Params = eventpro_graph::NoParams;

    fn build(_: (), _ctx: &eventpro_graph::BuildContext) -> Result<Box<dyn eventpro_graph::Operator>, eventpro_graph::OpError> {
        Ok(Box::new(Panicker(0)))
    }
}

#[test]
fn operator_panic_stops_run_names_node_and_sinks_flush() {
    use eventpro_graph::{OpSpec, Registry, Role};
    // The real registry plus a test op that panics.
    let mut ops: Vec<OpSpec> = eventpro_operators::registry().ops.iter().map(|o| OpSpec { ..*o }).collect();
    ops.push(OpSpec {
        name: "test.panic",
        role: Role::Transform,
        doc: "panics on its second message",
        inputs: PANIC_PORTS,
        outputs: PANIC_PORTS,
        params_schema: eventpro_graph::params_schema::<eventpro_graph::NoParams>,
        prepare: eventpro_graph::prepare::<Panicker>,
    });
    let registry: &'static Registry = Box::leak(Box::new(Registry { ops }));
    let dir = temp_dir("panic");
    let graph = dir.join("g.yaml");
    let data = fixtures().join("data/dot64x48.csv");
    std::fs::write(
        &graph,
        format!(
            "name: panic\nnodes:\n  - {{ id: cam, op: source.file, params: {{ path: {}, packet_events: 50 }} }}\n  - {{ id: bad, op: test.panic, inputs: {{ events: cam.events }} }}\n  - {{ id: rate, op: stats.event_rate, inputs: {{ events: bad.events }} }}\n  - {{ id: out, op: sink.table, params: {{ name: event_rate }}, inputs: {{ rows: rate.rows }} }}\n",
            data.display()
        ),
    )
    .expect("graph");
    let e = load(&graph, &[], registry).unwrap_or_else(|d| panic!("{d}"));
    let p = plan(&e.composed, &e.trials[0], registry).unwrap_or_else(|d| panic!("{d}"));
    let run = run_trial(&e.composed, &e.trials[0], p, &dir.join("runs"), &build(), &Progress::default()).expect("run dir");
    assert!(!run.outcome.complete());
    let f = &run.outcome.failures[0];
    assert_eq!((f.node.as_str(), f.op.as_str()), ("bad", "test.panic"));
    assert!(f.message.contains("panicked") && f.message.contains("boom on message 2"), "{}", f.message);
    // The first packet made it through and was flushed.
    assert_eq!(column_sum(&run.dir.join("tables/event_rate.csv"), "events"), 50);
    let prov: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.dir.join("provenance.json")).expect("prov")).expect("json");
    assert_eq!(prov["status"], "incomplete");
}

/// Count Every Rotation end to end on the simulated testbed: filter, k-means, adaptive
/// batches, CMax, scored against the simulator's truth.
#[test]
fn cer_pipeline_on_the_indoor_testbed_is_accurate() {
    let runs = run_graph(&repo().join("experiments/cer/indoor.yaml"), &[set("cam.duration_s", "0.2")], &temp_dir("cer"));
    assert!(runs[0].1);
    let df = read_parquet(&runs[0].0.join("tables/speed_estimates.parquet")).expect("speed_estimates");
    let columns: Vec<&str> = df.get_column_names().iter().map(|c| c.as_str()).collect();
    assert_eq!(
        columns,
        [
            "trial",
            "propeller",
            "cx",
            "cy",
            "t_us",
            "rpm",
            "direction",
            "rpm_truth",
            "method",
            "batch_events",
            "latency_us",
            "compute_us",
            "objective",
            "rel_error",
            "t_start_us"
        ]
    );
    let rel = df.column("rel_error").expect("rel_error").as_materialized_series().f64().expect("f64").clone();
    let errors: Vec<f64> = (0..rel.len()).filter_map(|i| rel.get(i)).collect();
    assert!(errors.len() >= 40, "{} estimates", errors.len());
    let rmae = 100.0 * errors.iter().sum::<f64>() / errors.len() as f64;
    assert!(rmae < 0.2, "RMAE {rmae:.3} % over {} estimates", errors.len());
}

/// Trials of the quick profile (`eventpro paper-figures --quick --dry-run` lists them).
const QUICK_TRIALS: usize = 24;

#[test]
fn paper_figures_quick_profile_writes_figures_and_report_and_skips_unchanged_trials() {
    let out = crate::support::temp_dir("paper-quick");
    let experiments = crate::support::repo().join("experiments/paper");
    let args =
        ["paper-figures", "--quick", "--quiet", "--experiments", experiments.to_str().expect("utf8"), "--out", out.to_str().expect("utf8")];
    let first = crate::support::eventpro(&args);
    assert!(first.status.success(), "{}", crate::support::text(&first));
    let report = std::fs::read_to_string(out.join("REPORT.md")).expect("REPORT.md");
    for needle in [
        "Fig. 14",
        "Fig. 15",
        "Fig. 16",
        "Fig. 17",
        "Fig. 18",
        "**Table 1**",
        "**Events point**",
        "**paper**",
        "EventPro (CMax)",
        "Ev-Tach",
        "EEPPR",
        "seeds",
    ] {
        assert!(report.contains(needle), "REPORT.md lacks `{needle}`:\n{report}");
    }
    for fig in ["fig14_overall", "fig15_robustness"] {
        let png = std::fs::metadata(out.join(format!("figures/{fig}.png"))).expect("png");
        assert!(png.len() > 10_000, "{fig}.png is {} bytes", png.len());
        let rows = crate::support::read_lines(&out.join(format!("data/{fig}.csv")));
        assert!(rows.len() > 3, "{fig}.csv: {rows:?}");
        // Every method produced numbers for at least one trial.
        for m in ["cmax", "evtach", "eeppr"] {
            assert!(rows.iter().any(|r| r.contains(m) && r.split(',').nth(4).is_some_and(|v| !v.is_empty())), "{fig}: no {m} RMAE");
        }
    }
    // Fig. 17: every estimator has an error in every quick case.
    let rows = crate::support::read_lines(&out.join("data/fig17_localization.csv"));
    assert!(
        rows.len() >= 3 && rows[1..].iter().all(|r| r.split(',').skip(1).all(|v| v.parse::<f64>().is_ok_and(f64::is_finite))),
        "{rows:?}"
    );
    let png = std::fs::metadata(out.join("figures/fig16_commands.png")).expect("fig16 png");
    assert!(png.len() > 10_000);
    let rows = crate::support::read_lines(&out.join("data/fig16_commands.csv"));
    for m in ["svm", "tree", "knn", "nb"] {
        assert!(
            rows.iter().any(|r| r.contains(&format!(",{m},")) && r.split(',').nth(2).is_some_and(|v| !v.is_empty())),
            "fig16: no {m} accuracy"
        );
    }
    for case in ["body_10", "body_history_10"] {
        assert!(rows.iter().any(|r| r.starts_with(&format!("{case},svm,"))), "fig16: no {case} row: {rows:?}");
    }
    // Fig. 18b: localization on Count Every Rotation speeds from events, with and without rain.
    // The rain flight does not start on the pad: no take-off columns there.
    let rows = crate::support::read_lines(&out.join("data/fig18_conditions.csv"));
    let header: Vec<&str> = rows[0].split(',').collect();
    let scored: Vec<usize> = ["ekf_lstm_m", "gps_m", "kf_const_velocity_m", "lstm_only_m"]
        .iter()
        .map(|c| header.iter().position(|h| h == c).unwrap_or_else(|| panic!("fig18: no {c} column: {header:?}")))
        .collect();
    for level in ["rain_none", "rain_severe"] {
        assert!(
            rows.iter().any(|r| {
                let v: Vec<&str> = r.split(',').collect();
                r.starts_with(&format!("{level},")) && scored.iter().all(|&i| v[i].parse::<f64>().is_ok_and(f64::is_finite))
            }),
            "fig18: no {level} errors: {rows:?}"
        );
    }
    assert!(report.contains("*Rain*"), "REPORT.md lacks the rain paragraph");
    // Nothing changed: every trial is skipped, the report is rebuilt.
    let second = crate::support::eventpro(&args);
    let text = crate::support::text(&second);
    assert!(second.status.success() && text.contains(&format!(" 0 run, {QUICK_TRIALS} unchanged")), "{text}");
    // The report alone, from the runs.
    let again = out.join("again");
    let rep = crate::support::eventpro(&["report", out.join("runs").to_str().expect("utf8"), "--out", again.to_str().expect("utf8")]);
    assert!(rep.status.success(), "{}", crate::support::text(&rep));
    assert!(again.join("figures/fig14_overall.png").exists() && again.join("REPORT.md").exists());
    shards_merge_into_the_unsharded_report(&out, &experiments);
}

/// Three shards run as separate processes, through the scheduler wrapper the Slurm and
/// Kubernetes jobs call (deploy/run-shard.sh, both index conventions), merged by `eventpro
/// report`, give the figure tables of the unsharded run in `unsharded`; a shard lost is
/// listed trial by trial.
fn shards_merge_into_the_unsharded_report(unsharded: &std::path::Path, experiments: &std::path::Path) {
    let root = crate::support::temp_dir("paper-shards");
    let shard_dir = |i: usize| root.join(format!("shard-{i}-of-3"));
    let started = std::time::Instant::now();
    let children: Vec<std::process::Child> = (0..3)
        .map(|i| {
            let mut c = std::process::Command::new("bash");
            c.arg("deploy/run-shard.sh")
                .env("EVENTPRO", env!("CARGO_BIN_EXE_eventpro"))
                .env("PROFILE", "quick")
                .env("EXPERIMENTS", experiments)
                .env("OUT", &root)
                .env("JOBS", "1")
                .env_remove("SHARDS")
                .current_dir(crate::support::repo())
                .stdout(std::process::Stdio::piped())
                .stderr(std::process::Stdio::piped());
            if i < 2 {
                // A Slurm job array --array=0-2.
                c.env("SLURM_ARRAY_TASK_ID", i.to_string())
                    .env("SLURM_ARRAY_TASK_COUNT", "3")
                    .env("SLURM_ARRAY_TASK_MIN", "0")
                    .env("SLURM_ARRAY_TASK_MAX", "2")
                    .env_remove("JOB_COMPLETION_INDEX");
            } else {
                // A Kubernetes Indexed Job with completions: 3.
                c.env("JOB_COMPLETION_INDEX", i.to_string()).env("SHARDS", "3").env_remove("SLURM_ARRAY_TASK_ID");
            }
            c.spawn().expect("spawn a shard")
        })
        .collect();
    let mut owned = Vec::new();
    for (i, child) in children.into_iter().enumerate() {
        let o = child.wait_with_output().expect("shard output");
        let text = crate::support::text(&o);
        assert!(o.status.success() && text.contains(&format!("shard {i}/3 of {QUICK_TRIALS} trials: ")), "shard {i}: {text}");
        // A shard runs its trials only and leaves the report to the merge.
        assert!(!shard_dir(i).join("REPORT.md").exists() && shard_dir(i).join("manifest.json").exists());
        owned.push(
            std::fs::read_dir(shard_dir(i).join("runs"))
                .expect("runs")
                .flatten()
                .map(|g| std::fs::read_dir(g.path()).expect("graph").count())
                .sum::<usize>(),
        );
    }
    assert_eq!(owned.iter().sum::<usize>(), QUICK_TRIALS, "the shards together ran every trial once: {owned:?}");
    println!("3 shards of the quick profile: {:.1} s", started.elapsed().as_secs_f64());
    let report = |trees: &[std::path::PathBuf], out: &std::path::Path| {
        let mut args: Vec<String> = vec!["report".into()];
        args.extend(trees.iter().map(|t| t.display().to_string()));
        args.extend(["--out".into(), out.display().to_string()]);
        let o = crate::support::eventpro(&args.iter().map(String::as_str).collect::<Vec<_>>());
        assert!(o.status.success(), "{}", crate::support::text(&o));
        crate::support::text(&o)
    };
    // The pattern is expanded by eventpro (no shell here); shard 0 given twice counts once.
    let merged = root.join("merged");
    let text = report(&[root.join("shard-*"), shard_dir(0)], &merged);
    assert!(text.contains(&format!("trials: {QUICK_TRIALS} from 4 run tree(s) of {QUICK_TRIALS} expected, 0 missing")), "{text}");
    // Timings differ from run to run; every other figure value must be the same.
    let untimed = |path: &std::path::Path| -> Vec<String> {
        let rows = crate::support::read_lines(path);
        let header: Vec<&str> = rows[0].split(',').collect();
        let keep: Vec<bool> = header.iter().map(|h| !h.contains("latency") && !h.contains("compute")).collect();
        rows.iter()
            .map(|r| split_csv(r).into_iter().zip(&keep).filter(|(_, k)| **k).map(|(v, _)| v).collect::<Vec<_>>().join(","))
            .collect()
    };
    for table in ["fig14_overall", "fig15_robustness", "fig16_commands", "fig17_localization", "fig18_conditions", "trials_per_point"] {
        let (a, b) = (unsharded.join(format!("data/{table}.csv")), merged.join(format!("data/{table}.csv")));
        assert_eq!(untimed(&a), untimed(&b), "{table}.csv: unsharded vs 3 shards merged");
    }
    let md = std::fs::read_to_string(merged.join("REPORT.md")).expect("REPORT.md");
    let twice = format!(
        "{QUICK_TRIALS} trial(s) expected; {QUICK_TRIALS} trial(s) in this report; {} found twice under the same key (counted once)",
        owned[0]
    );
    assert!(md.contains(&twice), "{md}");
    // A shard lost: the report still builds, and names each trial it lacks.
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(shard_dir(1).join("manifest.json")).expect("manifest")).expect("json");
    let lost: Vec<String> = manifest["trials"]
        .as_array()
        .expect("trials")
        .iter()
        .filter(|t| t["shard"] == 1)
        .map(|t| format!("`{}/{}` (shard 1): not run", t["graph"].as_str().expect("graph"), t["trial"].as_str().expect("trial")))
        .collect();
    std::fs::remove_dir_all(shard_dir(1)).expect("delete shard 1");
    let partial = root.join("partial");
    let text = report(&[root.join("shard-*")], &partial);
    assert!(text.contains(&format!("{} missing", lost.len())), "{text}");
    let md = std::fs::read_to_string(partial.join("REPORT.md")).expect("REPORT.md");
    assert!(md.contains(&format!("**Missing: {} trial(s)**", lost.len())), "{md}");
    for line in &lost {
        assert!(md.contains(line), "REPORT.md does not list {line}:\n{md}");
    }
    assert_eq!(crate::support::read_lines(&partial.join("data/missing_trials.csv")).len(), lost.len() + 1);
}

/// A CSV line's fields (double-quoted fields may hold commas).
fn split_csv(line: &str) -> Vec<String> {
    let (mut fields, mut field, mut quoted) = (Vec::new(), String::new(), false);
    for c in line.chars() {
        match c {
            '"' => quoted = !quoted,
            ',' if !quoted => fields.push(std::mem::take(&mut field)),
            c => field.push(c),
        }
    }
    fields.push(field);
    fields
}

/// A real SIGINT or SIGTERM mid-run: the sources end their streams, every sink writes a
/// whole table and a whole `.rrd`, provenance says `interrupted`, the exit code is 130.
#[cfg(unix)]
#[test]
fn a_signal_mid_run_flushes_the_sinks_and_marks_the_run_interrupted() {
    for signal in ["INT", "TERM"] {
        let out = temp_dir(&format!("signal-{signal}"));
        let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_eventpro"))
            .args(["run", "experiments/quickstart.yaml", "--set", "cam.duration_s=120", "--set", "pace=realtime", "-q", "--out"])
            .arg(&out)
            .current_dir(repo())
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .expect("start a long run");
        let dir = out.join("quickstart/default");
        // Under way: the run directory exists and some sensor time has streamed.
        let started = std::time::Instant::now();
        while !dir.join("provenance.json").exists() && started.elapsed().as_secs() < 60 {
            std::thread::sleep(std::time::Duration::from_millis(50));
        }
        std::thread::sleep(std::time::Duration::from_millis(1500));
        let kill = std::process::Command::new("kill").arg(format!("-{signal}")).arg(child.id().to_string()).status().expect("kill");
        assert!(kill.success());
        let sent = std::time::Instant::now();
        let status = loop {
            if let Some(s) = child.try_wait().expect("wait") {
                break s;
            }
            if sent.elapsed().as_secs() > 30 {
                let _ = child.kill();
                panic!("SIG{signal}: the run did not stop within 30 s");
            }
            std::thread::sleep(std::time::Duration::from_millis(50));
        };
        let output = child.wait_with_output().expect("output");
        let text = crate::support::text(&output);
        assert_eq!(status.code(), Some(130), "SIG{signal}: {text}");
        let stdout = String::from_utf8_lossy(&output.stdout);
        assert!(text.contains("interrupted") && stdout.trim_end().ends_with(&dir.display().to_string()), "SIG{signal}: {text}");
        let provenance: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("provenance.json")).expect("provenance")).expect("json");
        assert_eq!(provenance["status"], "interrupted", "SIG{signal}");
        let wall = provenance["wall_s"].as_f64().expect("wall_s");
        assert!(wall < 60.0, "SIG{signal}: the run went on for {wall} s of a 120 s recording");
        // Whole tables (readable, with rows), no temporary files left, a valid .rrd.
        let estimates = read_parquet(&dir.join("tables/speed_estimates.parquet")).expect("speed_estimates");
        assert!(estimates.height() > 0, "SIG{signal}: no estimates flushed");
        assert_eq!(read_lines(&dir.join("tables/speed_estimates.csv")).len(), estimates.height() + 1);
        let leftovers: Vec<_> = std::fs::read_dir(dir.join("tables"))
            .expect("tables")
            .flatten()
            .filter(|e| e.file_name().to_string_lossy().contains(".tmp"))
            .collect();
        assert!(leftovers.is_empty(), "{leftovers:?}");
        verify_rrd(&dir.join("logs/quickstart.rrd"));
    }
}

/// Our EEPPR port against numbers the reference implementation itself produced on the same
/// events (tests/fixtures/eeppr_reference.json, made by tools/eeppr_reference.py): within
/// 0.5 % wherever the reference gives a frequency, and none where it gives none.
#[test]
fn eeppr_port_agrees_with_the_reference_implementation() {
    let fixture: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(fixtures().join("eeppr_reference.json")).expect("fixture")).expect("json");
    let dir = temp_dir("eeppr-reference");
    for case in fixture["cases"].as_array().expect("cases") {
        let name = case["name"].as_str().expect("name");
        let path = if let Some(sim) = case.get("sim") {
            let duration = sim["duration"].as_f64().unwrap_or(0.3).to_string();
            let path = dir.join(format!("{}-{duration}.raw", sim["seed"]));
            let n = |k: &str| sim[k].as_i64().expect("number").to_string();
            let o = crate::support::eventpro(&[
                "sim",
                "--rpm",
                &n("rpm"),
                "--blades",
                &n("blades"),
                "--duration",
                &duration,
                "--seed",
                &n("seed"),
                "--out",
                &path.display().to_string(),
            ]);
            assert!(o.status.success(), "{name}: {}", crate::support::text(&o));
            path
        } else {
            let Some(data) = shared_data() else {
                println!("SKIP {name}: ../shared/data absent");
                continue;
            };
            data.join(case["file"].as_str().expect("file"))
        };
        let mut reader = eventpro_events::open(&path).expect("open");
        let mut events = EventPacket::default();
        while reader.read_into(&mut events, 1 << 16).expect("read") > 0 {}
        let r: Vec<u16> = case["roi"].as_array().expect("roi").iter().map(|v| v.as_u64().expect("px") as u16).collect();
        let roi = eventpro_cer::eeppr::Roi { x0: r[0], y0: r[1], x1: r[2], y1: r[3] };
        let read_t = case["read_t_us"].as_i64().expect("read_t_us");
        let ours = eventpro_cer::eeppr::estimate(&events, roi, read_t, &eventpro_cer::eeppr::EepprParams::default()).frequency_hz;
        match case["reference_hz"].as_f64() {
            Some(reference) => {
                let ours = ours.unwrap_or_else(|| panic!("{name}: the reference gives {reference} Hz, the port nothing"));
                println!("{name}: reference {reference:.4} Hz, port {ours:.4} Hz");
                assert!((ours - reference).abs() / reference < 5e-3, "{name}: reference {reference} Hz, port {ours} Hz");
            }
            None => assert_eq!(ours, None, "{name}: the reference gives no frequency"),
        }
    }
}

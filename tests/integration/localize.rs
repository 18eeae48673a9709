//! Localization in the product (paper section 4.2): `eventpro train-lstm`, the estimators
//! `fuse.ekf`, `fuse.kf_const_velocity`, `predict.lstm`, `metrics.position_error`, their
//! tables and Rerun tracks; the real PX4 logs.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::support::{eventpro, read_lines, shared_data, temp_dir, text, verify_rrd};

/// A small model trained in seconds (2 flights, 2 epochs).
fn tiny_model(dir: &Path, extra: &[&str]) -> PathBuf {
    let mut args = vec![
        "train-lstm",
        "--flights",
        "2",
        "--validation",
        "1",
        "--epochs",
        "2",
        "--hidden",
        "8",
        "--history",
        "6",
        "--horizon",
        "3",
        "--altitude",
        "10:15",
        "--out",
        dir.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let o = eventpro(&args);
    assert!(o.status.success(), "{}", text(&o));
    let t = text(&o);
    assert!(t.contains("epoch   1: loss") && t.contains("best epoch"), "{t}");
    assert!(dir.join("lstm.safetensors").exists());
    dir.join("lstm.json")
}

/// `source -> mean_axis_m` of a position_summary CSV.
fn summary(path: &Path) -> BTreeMap<String, f64> {
    let lines = read_lines(path);
    let header: Vec<&str> = lines[0].split(',').collect();
    let (s, m) = (header.iter().position(|h| *h == "source").unwrap(), header.iter().position(|h| *h == "mean_axis_m").unwrap());
    lines[1..].iter().map(|l| l.split(',').collect::<Vec<_>>()).map(|c| (c[s].to_string(), c[m].parse().unwrap())).collect()
}

#[test]
fn train_lstm_then_localize_a_vertical_flight_with_every_estimator() {
    let out = temp_dir("localize");
    let model = tiny_model(&out.join("model"), &[]);
    let saved: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&model).unwrap()).unwrap();
    assert_eq!(saved["config"]["rotors"], 6, "delivery hexacopter");
    assert_eq!(saved["data"]["flights"].as_array().unwrap().len(), 3);
    let m = model.to_str().unwrap();
    let sets = [
        format!("ekf.model_file={m}"),
        format!("ekf_takeoff.model_file={m}"),
        format!("lstm.model_file={m}"),
        "flight.altitude_m=10".into(),
        "measured.distance_m=10".into(),
    ];
    let mut args = vec!["run", "experiments/erc/localize_vertical.yaml", "--quiet", "--out", out.to_str().unwrap()];
    for s in &sets {
        args.extend(["--set", s]);
    }
    let o = eventpro(&args);
    assert!(o.status.success(), "{}", text(&o));
    let run = out.join("localize_vertical/default");
    let s = summary(&run.join("tables/position_summary.csv"));
    assert!(saved["fusion_takeoff"]["process_scale"].is_number(), "the take-off filter is tuned too: {}", saved["fusion_takeoff"]);
    for source in ["gps", "kf_const_velocity", "ekf_lstm", "lstm_only", "ekf_lstm_takeoff", "kf_const_velocity_takeoff"] {
        let e = s.get(source).unwrap_or_else(|| panic!("no {source} in {s:?}"));
        assert!(e.is_finite() && *e > 0.0, "{source}: {e}");
    }
    // Consumer GPS has metres of error; every filter must stay within a few metres of the truth.
    assert!(s["ekf_lstm"] < 5.0 && s["kf_const_velocity"] < 5.0, "{s:?}");
    let header = read_lines(&run.join("tables/positions_ekf.csv"))[0].clone();
    for c in ["t_us", "source", "x", "y", "z", "sigma_x"] {
        assert!(header.split(',').any(|h| h == c), "positions lack {c}: {header}");
    }
    // The resolved graph records the model file absolutely.
    let resolved = std::fs::read_to_string(run.join("graph.resolved.yaml")).unwrap_or_default();
    assert!(resolved.contains("lstm.json"), "{resolved}");
    verify_rrd(&run.join("logs/flight.rrd"));
    // A model whose thrust fit predates the per-flight fit (no spread recorded) still runs,
    // with a warning to retrain it; the model trained here gets none.
    let retrain = "retrain it with `eventpro train-lstm`";
    let provenance = |run: &Path| std::fs::read_to_string(run.join("provenance.json")).unwrap_or_default();
    assert!(!provenance(&run).contains(retrain), "{}", provenance(&run));
    let mut old = saved.clone();
    for field in ["scale_sigma", "common_scale_residual_mps2"] {
        old["thrust"].as_object_mut().expect("a thrust fit").remove(field);
    }
    let old_model = out.join("model/old.json");
    std::fs::write(&old_model, serde_json::to_string(&old).unwrap()).unwrap();
    std::fs::copy(out.join("model/lstm.safetensors"), out.join("model/old.safetensors")).unwrap();
    let old_out = out.join("old");
    let takeoff = format!("ekf_takeoff.model_file={}", old_model.display());
    let mut args = vec!["run", "experiments/erc/localize_vertical.yaml", "--quiet", "--out", old_out.to_str().unwrap()];
    for s in sets.iter().filter(|s| !s.starts_with("ekf_takeoff.")).chain([&takeoff]) {
        args.extend(["--set", s]);
    }
    let o = eventpro(&args);
    assert!(o.status.success(), "{}", text(&o));
    let warned = provenance(&old_out.join("localize_vertical/default"));
    assert!(warned.contains(retrain), "{warned}");
}

#[test]
fn a_model_for_another_airframe_is_refused_with_the_propeller_counts() {
    let out = temp_dir("localize-airframe");
    let script = out.join("quad.yaml");
    std::fs::write(&script, "airframe: quad_10in\n").unwrap();
    let model = tiny_model(&out.join("model"), &[script.to_str().unwrap()]);
    let m = model.to_str().unwrap();
    let (a, b, c) = (format!("ekf.model_file={m}"), format!("lstm.model_file={m}"), format!("ekf_takeoff.model_file={m}"));
    let o = eventpro(&[
        "run",
        "experiments/erc/localize_vertical.yaml",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
        "--set",
        &a,
        "--set",
        &b,
        "--set",
        &c,
        "--set",
        "flight.altitude_m=10",
    ]);
    let t = text(&o);
    assert!(!o.status.success() && t.contains("speeds of 6 propellers arrived; the trajectory model was trained on 4"), "{t}");
    // Fine-tuned on the start of a quad flight's tables, the rest held out.
    let flight = out.join("flight");
    let o = eventpro(&["flight", script.to_str().unwrap(), "--seed", "3", "--out", flight.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o));
    let tables = flight.join("flight/default/tables");
    let tune = |until: &str, into: &str| {
        let args = ["fine-tune-lstm", m, "--tables", tables.to_str().unwrap(), "--train-until-s", until, "--epochs", "2", "--out"];
        let dir = out.join(into);
        let mut args: Vec<&str> = args.to_vec();
        args.push(dir.to_str().unwrap());
        (eventpro(&args), dir)
    };
    let (o, tuned) = tune("20", "tuned");
    assert!(o.status.success(), "{}", text(&o));
    let saved: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(tuned.join("lstm.json")).unwrap()).unwrap();
    assert!(saved["data"]["fine_tuned_from"].is_string() && saved["fusion"]["process_scale"].is_number(), "{saved}");
    assert_eq!(saved["data"]["train_until_s"], 20.0);
    // The thrust law is refitted on the flight's first 20 s (200 steps at 10 Hz), not the base's.
    let base: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&model).unwrap()).unwrap();
    let steps = saved["thrust"]["steps"].as_u64().unwrap_or(0);
    assert!(steps > 50 && steps <= 200 && saved["thrust"] != base["thrust"], "{} against the base's {}", saved["thrust"], base["thrust"]);
    let (o, _) = tune("1000000", "too-late");
    assert!(!o.status.success() && text(&o).contains("expected more than 0 and less than the flight's"), "{}", text(&o));
}

/// An unconnected optional port does not shift the ports after it: `c` is scored as `c`
/// (a track without a `source` column is named by its port), the truth against itself.
#[test]
fn tracks_keep_their_declared_ports_when_an_optional_one_is_unconnected() {
    let out = temp_dir("localize-ports");
    let graph = out.join("ports.yaml");
    std::fs::write(
        &graph,
        concat!(
            "name: ports\nnodes:\n",
            "  - { id: flight, op: sim.flight, params: { mission: vertical, altitude_m: 5, hover_s: 1 } }\n",
            "  - { id: error, op: metrics.position_error, inputs: { reference: flight.truth, a: flight.gps, c: flight.truth } }\n",
            "  - { id: summary, op: sink.table, params: { name: position_summary }, inputs: { rows: error.summary } }\n",
        ),
    )
    .unwrap();
    let o = eventpro(&["run", graph.to_str().unwrap(), "--quiet", "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o));
    let s = summary(&out.join("ports/default/tables/position_summary.csv"));
    assert_eq!(s.keys().collect::<Vec<_>>(), ["c", "gps"], "{s:?}");
    assert!(s["c"] < 1e-9 && s["gps"] > 0.1, "{s:?}");
}

#[test]
fn train_lstm_rejects_bad_ranges_before_simulating() {
    let out = temp_dir("localize-bad");
    let o = eventpro(&["train-lstm", "--altitude", "50:10", "--out", out.to_str().unwrap()]);
    assert!(!o.status.success() && text(&o).contains("expected MIN:MAX with MIN <= MAX"), "{}", text(&o));
}

/// On the real PX4 logs: GPS alone and the constant-velocity KF against PX4's own estimate.
#[test]
fn real_logs_localize_against_px4s_own_estimate() {
    let Some(data) = shared_data() else {
        println!("SKIP real_logs_localize: ../shared/data is absent");
        return;
    };
    let out = temp_dir("localize-real");
    for log in ["px4_fmuv3_quad_escrpm_gps_mission.ulg", "px4_fmuv6xrt_x500_gps_motors.ulg"] {
        let path = data.join("flightlogs").join(log);
        let graph = out.join(format!("{log}.yaml"));
        std::fs::write(
            &graph,
            format!(
                "name: real\nnodes:\n  - {{ id: flight, op: source.ulog, params: {{ path: \"{}\" }} }}\n  \
                 - {{ id: kf, op: fuse.kf_const_velocity, inputs: {{ gps: flight.gps }} }}\n  \
                 - {{ id: error, op: metrics.position_error, inputs: {{ reference: flight.truth, a: flight.gps, b: kf.positions }} }}\n  \
                 - {{ id: summary, op: sink.table, params: {{ name: position_summary }}, inputs: {{ rows: error.summary }} }}\n",
                path.display()
            ),
        )
        .unwrap();
        let o = eventpro(&["run", graph.to_str().unwrap(), "--quiet", "--out", out.join(log).to_str().unwrap()]);
        assert!(o.status.success(), "{log}: {}", text(&o));
        let s = summary(&out.join(log).join("real/default/tables/position_summary.csv"));
        println!("{log}: {s:?}");
        assert!(s["gps"].is_finite() && s["kf_const_velocity"].is_finite(), "{log}: {s:?}");
    }
}

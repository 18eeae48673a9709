//! The command line: exit codes, messages, file commands, generated schema.

use crate::support::{column, eventpro, fixtures, repo, shared_data, temp_dir, text};

#[test]
fn validate_reports_every_problem_and_exits_2() {
    let f = fixtures().join("invalid-many-problems.yaml");
    let o = eventpro(&["validate", &f.display().to_string()]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    let msg = text(&o);
    assert_eq!(msg.matches("error: ").count(), 3, "{msg}");
    let o = eventpro(&["validate", "tests/fixtures/valid-minimal.yaml", "tests/fixtures/valid-sweep.yaml"]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("valid-sweep.yaml: 6 trial(s)"));
}

#[test]
fn ops_lists_ports_params_and_docs() {
    let o = eventpro(&["ops"]);
    assert!(o.status.success());
    let t = text(&o);
    for needle in [
        "source.file",
        "output events: EventPacket",
        "sink.table",
        "input  rows: Rows",
        "window_us: integer in 1..=60000000 (default 1000)",
        "path: string (required)",
    ] {
        assert!(t.contains(needle), "`{needle}` missing from:\n{t}");
    }
    let o = eventpro(&["ops", "no.such"]);
    assert!(!o.status.success());
    assert!(text(&o).contains("known ops:"));
}

#[test]
fn committed_schema_is_up_to_date() {
    let o = eventpro(&["schema"]);
    assert!(o.status.success());
    let committed = std::fs::read_to_string(repo().join("schema/graph.schema.json")).expect("schema/graph.schema.json is committed");
    assert_eq!(String::from_utf8_lossy(&o.stdout), committed, "run `eventpro schema --out schema/graph.schema.json`");
    let v: serde_json::Value = serde_json::from_str(&committed).expect("valid JSON");
    assert!(v["$defs"]["node"]["allOf"].as_array().is_some_and(|a| a.len() >= 6));
}

#[test]
fn graph_prints_mermaid_and_dot() {
    let o = eventpro(&["graph", "tests/fixtures/valid-fan-out-fan-in.yaml"]);
    assert!(o.status.success(), "{}", text(&o));
    let t = text(&o);
    assert!(t.starts_with("flowchart LR") && t.contains("left -->|\"events → a (EventPacket)\"| both"), "{t}");
    let o = eventpro(&["graph", "tests/fixtures/valid-minimal.yaml", "--format", "dot"]);
    assert!(text(&o).contains("\"cam\" -> \"rate\""));
}

#[test]
fn inspect_and_convert_round_trip() {
    let dir = temp_dir("convert");
    let csv = fixtures().join("data/dot64x48.csv");
    let raw = dir.join("dot.raw");
    let back = dir.join("back.csv");
    let o = eventpro(&["convert", &csv.display().to_string(), &raw.display().to_string()]);
    assert!(o.status.success(), "{}", text(&o));
    let o = eventpro(&["convert", &raw.display().to_string(), &back.display().to_string()]);
    assert!(o.status.success(), "{}", text(&o));
    let original: Vec<String> = std::fs::read_to_string(&csv).expect("csv").lines().skip(1).map(String::from).collect();
    let converted: Vec<String> = std::fs::read_to_string(&back).expect("csv").lines().map(String::from).collect();
    assert_eq!(original, converted, "CSV -> EVT3 -> CSV is lossless");
    let o = eventpro(&["inspect", &raw.display().to_string()]);
    let t = text(&o);
    assert!(t.contains("evt3") && t.contains("64x48") && t.contains("events:    600 (300 ON, 300 OFF)"), "{t}");
    let o = eventpro(&["convert", &csv.display().to_string(), &dir.join("x.bin").display().to_string()]);
    assert!(!o.status.success() && text(&o).contains("unknown output extension"));
}

#[test]
fn inspect_real_recordings() {
    let Some(data) = shared_data() else {
        println!("SKIP: ../shared/data absent");
        return;
    };
    let o = eventpro(&["inspect", &data.join("prophesee/spinner_gen3_evt2.raw").display().to_string()]);
    let t = text(&o);
    assert!(t.contains("evt2") && t.contains("640x480") && t.contains("539481 (367855 ON, 171626 OFF)"), "{t}");
    let o = eventpro(&["inspect", &data.join("prophesee/ncars_sample.dat").display().to_string()]);
    assert!(text(&o).contains("not in the header; events span 78x42"), "{}", text(&o));
}

#[test]
fn run_prints_run_directory_and_bad_set_is_located() {
    let out = temp_dir("cli-run");
    let o = eventpro(&["run", "tests/fixtures/valid-minimal.yaml", "--quiet", "--out", &out.display().to_string()]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(String::from_utf8_lossy(&o.stdout).trim_end().ends_with("minimal/default"));
    let o = eventpro(&["run", "tests/fixtures/valid-minimal.yaml", "--set", "rate.window_us=-5", "--out", &out.display().to_string()]);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o).contains("parameter `window_us`: -5 is out of range"), "{}", text(&o));
}

#[test]
fn readme_lists_every_operator() {
    let readme = std::fs::read_to_string(repo().join("README.md")).expect("README");
    for name in eventpro_operators::registry().names() {
        assert!(readme.contains(&format!("| `{name}` |")), "README's operator table lacks `{name}`");
    }
}

#[test]
fn sim_writes_a_recording_and_its_truth() {
    let dir = temp_dir("sim-cli");
    let rec = dir.join("drone.raw");
    let o = eventpro(&[
        "sim",
        "--scene",
        "drone",
        "--rpm",
        "4000",
        "--blades",
        "3",
        "--duration",
        "0.05",
        "--seed",
        "3",
        "--out",
        &rec.display().to_string(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let truth = std::fs::read_to_string(dir.join("drone.truth.csv")).expect("truth csv");
    let lines: Vec<&str> = truth.lines().collect();
    assert_eq!(lines[0], "propeller,t_us,rpm,phase_rad,cx,cy,radius_px,radius_minor_px,blades,direction");
    assert_eq!(lines.len(), 1 + 50 * 6, "6 propellers every ms for 50 ms");
    assert!(lines[1].starts_with("0,0,4000") && lines[1].contains(",3,"), "{}", lines[1]);
    assert!(dir.join("drone.truth.parquet").is_file());
    let o = eventpro(&["inspect", &rec.display().to_string()]);
    let t = text(&o);
    assert!(t.contains("evt3") && t.contains("1280x720"), "{t}");
    // A scene file with flags on top; a bad value is named.
    let scene = dir.join("scene.yaml");
    std::fs::write(&scene, "scene: drone\npropellers: 4\nview_angle_deg: 30\n").expect("scene");
    let o = eventpro(&["sim", &scene.display().to_string(), "--duration", "0.02", "--out", &dir.join("quad.raw").display().to_string()]);
    assert!(o.status.success(), "{}", text(&o));
    assert_eq!(std::fs::read_to_string(dir.join("quad.truth.csv")).expect("csv").lines().count(), 1 + 20 * 4);
    std::fs::write(&scene, "scene: drone\npropellers: 5\nblade: 2\n").expect("scene");
    let o = eventpro(&["sim", &scene.display().to_string(), "--out", &dir.join("bad.raw").display().to_string()]);
    assert!(!o.status.success());
    assert!(text(&o).contains("scene.yaml:3:1") && text(&o).contains("unknown field `blade`"), "{}", text(&o));
}

/// A recording that goes back in time, or has an event beyond the sensor it declares, stops
/// the run with the file and the event (the source checks whole packets, then looks for the
/// culprit).
#[test]
fn out_of_order_and_out_of_sensor_events_are_named() {
    let dir = temp_dir("bad-events");
    let rows = |ts: &[i64]| {
        let mut csv = String::from("t,x,y,p\n");
        for (i, t) in ts.iter().enumerate() {
            csv.push_str(&format!("{t},{},{},{}\n", i % 8, i % 4, i % 2));
        }
        csv
    };
    let back = dir.join("back.csv");
    let mut ts: Vec<i64> = (0..40).map(|i| i * 100).collect();
    ts[30] = 2000;
    std::fs::write(&back, rows(&ts)).expect("csv");
    let o = estimate(&back, &[], &dir.join("back"));
    let t = text(&o);
    assert!(!o.status.success() && t.contains("back.csv: events go back in time (2000 us after 2900 us, event 30 of a packet)"), "{t}");
    let wide = dir.join("wide.csv");
    std::fs::write(&wide, format!("%geometry:6,4\n{}", rows(&(0..40).map(|i| i * 100).collect::<Vec<_>>()))).expect("csv");
    let o = estimate(&wide, &[], &dir.join("wide"));
    let t = text(&o);
    assert!(!o.status.success() && t.contains("event at x=6, y=2 lies outside the 6x4 sensor"), "{t}");
}

#[test]
fn sim_same_seed_same_bytes() {
    let dir = temp_dir("sim-bytes");
    let run = |name: &str, seed: &str| {
        let out = dir.join(name);
        let o = eventpro(&["sim", "--scene", "drone", "--duration", "0.02", "--seed", seed, "--out", &out.display().to_string()]);
        assert!(o.status.success(), "{}", text(&o));
        std::fs::read(out).expect("recording")
    };
    let (a, b, c) = (run("a.raw", "5"), run("b.raw", "5"), run("c.raw", "6"));
    assert!(a == b, "same seed, different bytes");
    assert!(a != c, "different seed, same bytes");
}

#[test]
fn estimate_recovers_a_simulated_speed_from_the_recording_alone() {
    let dir = temp_dir("estimate");
    let rec = simulated_rotor(&dir, "0.1");
    let o = estimate(&rec, &[], &dir.join("run"));
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    let median = median_rpm(&t);
    assert!((median - 4200.0).abs() / 4200.0 < 5e-3, "{t}");
    // `eventpro sim` wrote the truth beside the recording: the estimates are scored.
    let rmae: f64 = t
        .lines()
        .find_map(|l| l.split("(truth 4200.0 RPM): RMAE ").nth(1)?.split(' ').next()?.parse().ok())
        .unwrap_or_else(|| panic!("no RMAE in:\n{t}"));
    assert!(rmae < 0.5, "{t}");
    // The committed template, with the truth table beside the recording set into it.
    let graph = std::fs::read_to_string(dir.join("run/estimate.yaml")).expect("graph");
    assert!(graph.contains("op: source.truth") && graph.contains("truth.path=") && graph.contains("rec.truth.parquet"), "{graph}");
    assert!(dir.join("run/estimate/default/tables/speed_estimates.csv").is_file());
    assert!(dir.join("run/estimate/default/logs/estimate.rrd").is_file());
    // The baselines through the same command; EEPPR cannot tell the direction.
    let o = estimate(&rec, &["--method", "evtach"], &dir.join("evtach"));
    let t = text(&o);
    let median = median_rpm(&t);
    assert!((median - 4200.0).abs() / 4200.0 < 0.03, "{t}");
    // Each Ev-Tach speed describes its two 0.5 ms slices: from the earlier one's start.
    let spans = |run: &str| -> Vec<i64> {
        let (end, start) = (estimates_column::<i64>(&dir.join(run), "t_us"), estimates_column::<i64>(&dir.join(run), "t_start_us"));
        end.iter().zip(start).map(|(e, s)| e - s).collect()
    };
    let evtach = spans("evtach");
    assert!(!evtach.is_empty() && evtach.iter().all(|&s| s == 1000), "{evtach:?}");
    // EEPPR on a recording shorter than its 0.5 s read window: one read over what there is.
    let o = estimate(&rec, &["--method", "eeppr"], &dir.join("eeppr"));
    let t = text(&o);
    let median = median_rpm(&t);
    assert!((median - 4200.0).abs() / 4200.0 < 0.03 && t.contains("direction unknown"), "{t}");
    let eeppr = spans("eeppr");
    assert!(eeppr.len() == 1 && eeppr[0] > 90_000 && eeppr[0] <= 100_000, "the read spans the recording: {eeppr:?}");
    // The hub refined near the segmentation's centre: the same speed.
    let o = estimate(&rec, &["--centre", "refine"], &dir.join("refine"));
    let t = text(&o);
    assert!(o.status.success() && (median_rpm(&t) - 4200.0).abs() / 4200.0 < 5e-3, "{t}");
    let graph = std::fs::read_to_string(dir.join("refine/estimate.yaml")).expect("graph");
    assert!(graph.contains("speed.centre=refine"), "{graph}");
    // Scored against the truth's mean over each batch instead of its end: a constant speed
    // scores the same.
    let o = estimate(&rec, &["--truth-at", "batch_mean"], &dir.join("mean"));
    let t2 = text(&o);
    assert!(o.status.success() && t2.contains(&format!("RMAE {rmae:.3}")), "{t2}");
    let graph = std::fs::read_to_string(dir.join("mean/estimate.yaml")).expect("graph");
    assert!(graph.contains("score.truth_at=batch_mean"), "{graph}");
    // One blade is accepted (the axis is then fitted, `centre: fit`).
    let o = estimate(&rec, &["--blades", "1"], &dir.join("one"));
    assert!(o.status.success(), "{}", text(&o));
    let graph = std::fs::read_to_string(dir.join("one/estimate.yaml")).expect("graph");
    assert!(graph.contains("blades: 1") && graph.contains("centre: fit"), "{graph}");
    // A truth table without a column it needs: the file and the column are named.
    let bad = dir.join("bad");
    std::fs::create_dir_all(&bad).expect("dir");
    std::fs::copy(&rec, bad.join("x.raw")).expect("copy");
    std::fs::write(bad.join("x.truth.csv"), "propeller,t_us\n0,0\n").expect("truth");
    let o = estimate(&bad.join("x.raw"), &[], &bad.join("run"));
    let t = text(&o);
    assert!(!o.status.success() && t.contains("x.truth.csv: column `rpm`: absent (columns: propeller, t_us)"), "{t}");
    let o = eventpro(&["estimate", &rec.display().to_string(), "--method", "icp"]);
    assert!(!o.status.success() && text(&o).contains("expected cmax, evtach or eeppr"), "{}", text(&o));
    let o = eventpro(&["estimate", &rec.display().to_string(), "--rpm-range", "3000:30"]);
    assert!(!o.status.success() && text(&o).contains("`3000:30`: expected MIN:MAX with MIN <= MAX"), "{}", text(&o));
    let o = eventpro(&["estimate", &rec.display().to_string(), "--rpm-range", "0:3000"]);
    assert!(!o.status.success() && text(&o).contains("`0:3000`: expected MIN:MAX with 0 < MIN < MAX"), "{}", text(&o));
    // The sample per pixel of radius (40 by default) and the rate controller (8 M events/s
    // with cmax about the disc, off with the baselines and an axis of our own) reach the
    // resolved graph; bad values are refused.
    let resolved = |run: &str| std::fs::read_to_string(dir.join(format!("{run}/estimate/default/graph.resolved.yaml"))).expect("graph");
    let defaults = resolved("run");
    assert!(defaults.contains("sample_events_per_radius_px: 40") && defaults.contains("max_rate_mev_s: 8.0"), "{defaults}");
    for uncapped in ["evtach", "refine", "one"] {
        let g = resolved(uncapped);
        assert!(g.contains("max_rate_mev_s: 0.0"), "{uncapped}: {g}");
    }
    let o = estimate(&rec, &["--events-per-radius-px", "15", "--max-rate-mev-s", "0"], &dir.join("sparse"));
    assert!(o.status.success() && (median_rpm(&text(&o)) - 4200.0).abs() / 4200.0 < 5e-3, "{}", text(&o));
    let graph = resolved("sparse");
    assert!(graph.contains("sample_events_per_radius_px: 15") && graph.contains("max_rate_mev_s: 0.0"), "{graph}");
    let o = eventpro(&["estimate", &rec.display().to_string(), "--events-per-radius-px=-3"]);
    assert!(!o.status.success() && text(&o).contains("`-3`: expected a number from 0 to 10000"), "{}", text(&o));
    let o = eventpro(&["estimate", &rec.display().to_string(), "--max-rate-mev-s=-1"]);
    assert!(!o.status.success() && text(&o).contains("`-1`: expected M events/s from 0"), "{}", text(&o));
}

#[test]
fn paper_profile_counts_the_papers_n_and_a_bad_shard_is_refused() {
    let o = eventpro(&["paper-figures", "--profile", "paper", "--dry-run", "--shard", "3/10"]);
    assert!(o.status.success(), "{}", text(&o));
    let t = text(&o);
    // N = 100 per condition: Fig. 14 has 8 conditions, Fig. 15 20.
    for needle in ["fig14_overall: 800 trials, 80 in shard 3/10", "fig15_robustness: 2000 trials, 200 in shard 3/10"] {
        assert!(t.contains(needle), "`{needle}` missing from:\n{t}");
    }
    for (shard, why) in [("3/3", "must be below the number of shards 3"), ("1", "expected I/N"), ("0/0", "at least 1")] {
        let o = eventpro(&["paper-figures", "--dry-run", "--shard", shard]);
        assert_eq!(o.status.code(), Some(2), "{shard}: {}", text(&o));
        assert!(text(&o).contains(why), "{shard}: {}", text(&o));
    }
    let o = eventpro(&["report", "/nonexistent/shard-*", "--out", &temp_dir("report-none").display().to_string()]);
    assert!(!o.status.success() && text(&o).contains("matches no run tree"), "{}", text(&o));
}

#[test]
fn run_shards_together_run_every_trial_once() {
    let out = temp_dir("run-shards");
    let mut seen = Vec::new();
    for i in 0..4 {
        let o =
            eventpro(&["run", "tests/fixtures/valid-sweep.yaml", "--shard", &format!("{i}/4"), "--out", &out.display().to_string(), "-q"]);
        assert!(o.status.success(), "{}", text(&o));
        let dir = out.join(format!("shard-{i}-of-4/sweep"));
        seen.extend(std::fs::read_dir(&dir).expect("shard tree").flatten().map(|e| e.file_name().to_string_lossy().into_owned()));
    }
    let count = seen.len();
    seen.sort();
    seen.dedup();
    assert_eq!((count, seen.len()), (6, 6), "{seen:?}");
}

#[test]
fn estimate_one_blade_on_the_real_spinner_finds_its_speed() {
    let Some(data) = shared_data() else {
        println!("SKIP: ../shared/data absent; this test reads the Prophesee spinner recording");
        return;
    };
    // A dark dot on a disc (19.6 rev/s per the EEPPR dataset, 19.4 from a fit of the dot's
    // angle): its axis is not its events' centroid. Before the axis was fitted in the
    // sensor's frame and the batcher's prior (about the dot, not the axis) was dropped,
    // this gave 2,400-5,000 RPM.
    let rec = data.join("prophesee/spinner_gen3_evt2.raw");
    let out = temp_dir("spinner-one-blade");
    let o = estimate(&rec, &["--blades", "1", "--rpm-range", "300:3000"], &out);
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    let median = median_rpm(&t);
    // Within 1 % of the independent fit (19.4 rev/s = 1164 RPM); the dataset's 19.6 rev/s is
    // 1 % above it, and a CMax of the whole clip about its best axis gives 1163 (docs/decisions.md).
    assert!((median - 1164.0).abs() / 1164.0 < 0.01, "median {median} RPM against 1164:\n{t}");
    // Under a turn long, short of the two turns of a window: one estimate, over all of it,
    // and the run says so.
    assert!(t.contains("propeller 0: 1 estimates"), "{t}");
    assert!(t.contains("warning: speed: propeller 0: the stream ended before a window spanned min_span_turns (2)"), "{t}");
    assert!(t.contains("direction +1"), "{t}");
}

#[test]
fn estimate_on_a_real_wheel_keeps_the_events_of_its_spin() {
    let Some(data) = shared_data() else {
        println!("SKIP: ../shared/data absent; this test reads a wheel recording");
        return;
    };
    // A hand-spun wheel (a bar through its hub, 5-8.5 rev/s at its peak, below 1 rev/s within
    // about 0.4 s, by an independent track of the bar's angle), seen through a 100 x 100 crop
    // that cuts the hub off-centre: its events centre 14 px beside the hub.
    // - The bar takes longer than the filter's window to cross a cell, so the polarity test
    //   dropped every event of the spin (1,350 of 137,177 kept, no estimate from 0.85 to
    //   1.18 s).
    // - About the segmentation's centre the speed ran 0.4-28 rev/s; about the searched hub it
    //   decays smoothly; with --min-events the wheel at rest gives no estimates.
    let rec = data.join("aedat4/wheel/wheel_11_34_19_100x100.aedat4");
    let out = temp_dir("wheel");
    let o = estimate(&rec, &["--rpm-range", "30:3000", "--centre", "search", "--min-events", "100"], &out);
    assert!(o.status.success(), "{}", text(&o));
    let dir = out.join("estimate/default/tables");
    let metrics = std::fs::read_to_string(dir.join("metrics.csv")).expect("metrics");
    let kept: u64 = metrics
        .lines()
        .find(|l| l.split(',').nth(1) == Some("filter"))
        .and_then(|l| l.split(',').nth(7)?.parse().ok())
        .unwrap_or_else(|| panic!("{metrics}"));
    assert!(kept > 100_000, "the filter kept {kept} of 137,177 events");
    let rows = crate::support::read_lines(&dir.join("speed_estimates.csv"));
    let (t_col, rpm_col) = (column(&rows[0], "t_us"), column(&rows[0], "rpm"));
    let first_event = 1_732_617_259_261_877;
    let estimates: Vec<(i64, f64)> = rows[1..]
        .iter()
        .filter_map(|r| {
            let f: Vec<&str> = r.split(',').collect();
            Some((f.get(t_col)?.parse::<i64>().ok()? - first_event, f.get(rpm_col)?.parse::<f64>().ok()? / 60.0))
        })
        .collect();
    let during = estimates.iter().filter(|(t, _)| (850_000..1_150_000).contains(t)).count();
    assert!(during >= 30, "{during} estimates during the spin");
    // Medians of 40 ms: the peak, then a decay below 1 rev/s, nothing after the wheel stops.
    let mut bins: std::collections::BTreeMap<i64, Vec<f64>> = Default::default();
    for &(t, rev_s) in &estimates {
        bins.entry(t / 40_000).or_default().push(rev_s);
    }
    let medians: Vec<(i64, f64)> = bins
        .into_iter()
        .map(|(b, mut v)| {
            v.sort_by(f64::total_cmp);
            (b * 40_000, v[v.len() / 2])
        })
        .collect();
    let peak = medians.iter().copied().max_by(|a, b| a.1.total_cmp(&b.1)).expect("estimates");
    assert!((5.0..=8.5).contains(&peak.1), "peak {peak:?} in {medians:?}");
    let after: Vec<(i64, f64)> = medians.iter().copied().filter(|(t, _)| *t > peak.0).collect();
    let slow = after.iter().find(|(_, v)| *v < 1.0).unwrap_or_else(|| panic!("no decay below 1 rev/s: {medians:?}"));
    assert!(slow.0 - peak.0 <= 400_000, "below 1 rev/s {} ms after the peak: {medians:?}", (slow.0 - peak.0) / 1000);
    let decay: Vec<f64> = after.iter().filter(|(t, _)| *t <= slow.0).map(|(_, v)| *v).collect();
    assert!(decay.windows(2).all(|w| w[1] <= w[0] * 1.1), "not a smooth decay: {medians:?}");
    let last = estimates.last().map_or(0, |e| e.0);
    assert!(last - slow.0 <= 300_000, "estimates {} ms after the wheel slowed: {medians:?}", (last - slow.0) / 1000);
}

#[test]
fn estimate_min_interval_spaces_the_estimates_of_a_propeller() {
    let dir = temp_dir("min-interval");
    let rec = simulated_rotor(&dir, "0.1");
    let times = |interval: &str| -> Vec<i64> {
        let out = dir.join(format!("run-{interval}"));
        // The paper's short batches (no rim travel), so that there is something to space out.
        let o = estimate(&rec, &["--min-interval-ms", interval, "--min-rim-travel-px", "0"], &out);
        assert!(o.status.success(), "{}", text(&o));
        estimates_column(&out, "t_us")
    };
    let (every, spaced) = (times("0"), times("10"));
    assert!(spaced.windows(2).all(|w| w[1] - w[0] >= 10_000), "{spaced:?}");
    assert!(every.windows(2).any(|w| w[1] - w[0] < 10_000) && spaced.len() < every.len(), "{} vs {}", every.len(), spaced.len());
    let o = eventpro(&["estimate", &rec.display().to_string(), "--min-interval-ms=5000"]);
    assert!(!o.status.success() && text(&o).contains("--min-interval-ms 5000: expected 0 to 1000"), "{}", text(&o));
}

#[test]
fn estimate_tracks_a_small_five_blade_disc_without_a_side_peak() {
    // A randomized matrix row (benches/scene_matrix.sh, seed 12 row 7): 5 blades, 26 px,
    // 31°, 2,981 RPM, 50 ms batches. Around the tracked speed its batches are scanned on
    // bigger cells first; refined within one coarse step of that scan's best, one estimate
    // climbed a side peak 0.65 % off.
    let dir = temp_dir("side-peak");
    let scene = dir.join("scene.yaml");
    let spec = "scene: indoor_testbed\nblades: 5\nradius_m: 0.0158\nview_angle_deg: 31\nrpm: 2981\nlux: 1000\nbackground_rate_hz: 4\nduration_s: 0.3\n";
    std::fs::write(&scene, spec).expect("scene");
    let rec = dir.join("rec.raw");
    let o = eventpro(&["sim", &scene.display().to_string(), "--seed", "12007", "--out", &rec.display().to_string()]);
    assert!(o.status.success(), "{}", text(&o));
    let out = dir.join("run");
    let o = estimate(&rec, &["--blades", "5"], &out);
    assert!(o.status.success(), "{}", text(&o));
    let wide: Vec<f64> = estimates_column::<f64>(&out, "rel_error").iter().map(|e| e.abs()).collect();
    assert!(wide.len() >= 4 && wide.iter().all(|&e| e < 2e-3), "{wide:?}");
    // The wiring: five blades, about the disc: the default bracket, each batch alone.
    let resolved = resolved_graph(&out);
    for line in ["tracked_bracket_steps: 2.0", "min_span_turns: 0.0", "span_events_of_newest_batch: false"] {
        assert!(resolved.contains(line), "no `{line}` in\n{resolved}");
    }
    // (With one coarse step, measured when this test was written, one estimate was 0.65 %
    // off: the side peak. Not asserted: it is the old failure, not a property to keep.)
}

#[test]
fn estimate_two_blades_about_the_disc_estimate_over_a_blade_period() {
    // The flags' wiring into the graph (the behaviour is tested on the operator).
    let dir = temp_dir("two-blade-windows");
    let rec = simulated_rotor(&dir, "0.05");
    let resolved = |flags: &[&str], name: &str| -> String {
        let out = dir.join(name);
        let o = estimate(&rec, flags, &out);
        assert!(o.status.success(), "{}", text(&o));
        resolved_graph(&out)
    };
    let disc = resolved(&["--blades", "2"], "disc");
    for line in ["min_span_turns: 0.5", "max_span_us: 20000", "span_events_of_newest_batch: true", "tracked_bracket_steps: 2.0"] {
        assert!(disc.contains(line), "no `{line}` in\n{disc}");
    }
    // The paper's λ test alone: the batcher's longest batch is its β of 8 bundles, 4 ms.
    assert!(resolved(&["--blades", "2", "--min-rim-travel-px", "0"], "lambda").contains("max_span_us: 4000"));
    let fit = resolved(&["--blades", "2", "--centre", "fit"], "fit");
    assert!(fit.contains("min_span_turns: 0.0") && fit.contains("tracked_bracket_steps: 1.0"), "{fit}");
    let explicit = resolved(&["--blades", "2", "--max-span-ms", "12", "--min-span-turns", "1"], "explicit");
    assert!(explicit.contains("max_span_us: 12000") && explicit.contains("min_span_turns: 1.0"), "{explicit}");
}

/// A simulated 4,200 RPM indoor rotor of `duration_s` (seed 9) at `dir/rec.raw`, its truth
/// beside it.
fn simulated_rotor(dir: &std::path::Path, duration_s: &str) -> std::path::PathBuf {
    let rec = dir.join("rec.raw");
    let o = eventpro(&["sim", "--rpm", "4200", "--duration", duration_s, "--seed", "9", "--out", &rec.display().to_string()]);
    assert!(o.status.success(), "{}", text(&o));
    rec
}

/// Column `name` of the `speed_estimates` table an `eventpro estimate --out OUT` run wrote.
fn estimates_column<T: std::str::FromStr>(out: &std::path::Path, name: &str) -> Vec<T> {
    let rows = crate::support::read_lines(&out.join("estimate/default/tables/speed_estimates.csv"));
    let col = column(&rows[0], name);
    rows[1..].iter().map(|r| r.split(',').nth(col).and_then(|v| v.parse().ok()).unwrap_or_else(|| panic!("{name} in {r}"))).collect()
}

/// The resolved graph an `eventpro estimate --out OUT` run wrote.
fn resolved_graph(out: &std::path::Path) -> String {
    std::fs::read_to_string(out.join("estimate/default/graph.resolved.yaml")).expect("resolved graph")
}

/// `eventpro estimate REC FLAGS --out OUT`.
fn estimate(rec: &std::path::Path, flags: &[&str], out: &std::path::Path) -> std::process::Output {
    let (rec, out) = (rec.display().to_string(), out.display().to_string());
    let mut args = vec!["estimate", rec.as_str()];
    args.extend_from_slice(flags);
    args.extend(["--out", out.as_str()]);
    eventpro(&args)
}

/// The median speed `eventpro estimate` prints (`propeller 0: N estimates, median X RPM`).
fn median_rpm(t: &str) -> f64 {
    t.lines().find_map(|l| l.split("median ").nth(1)?.split(' ').next()?.parse().ok()).unwrap_or_else(|| panic!("no median in:\n{t}"))
}

#[test]
fn every_command_says_what_it_does_in_the_help() {
    let o = eventpro(&["--help"]);
    assert!(o.status.success(), "{}", text(&o));
    let help = text(&o);
    let commands: Vec<&str> =
        help.lines().skip_while(|l| !l.starts_with("Commands:")).skip(1).take_while(|l| l.starts_with("  ")).collect();
    assert!(commands.len() > 10, "{help}");
    for line in commands {
        let mut words = line.split_whitespace();
        let name = words.next().unwrap_or_default();
        assert!(words.next().is_some(), "`{name}` has no description in `eventpro --help`:\n{help}");
    }
}

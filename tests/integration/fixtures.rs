//! Every `tests/fixtures/invalid-*.yaml` must fail validation with messages naming the
//! culprit (its `# expect:` lines) at its location (`# at: line:col`); every `valid-*.yaml`
//! must validate.

use eventpro_graph::run::load;

use crate::support::fixtures;

fn fixture_files(prefix: &str) -> Vec<std::path::PathBuf> {
    let mut v: Vec<_> = std::fs::read_dir(fixtures())
        .expect("fixtures dir")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.file_name().and_then(|n| n.to_str()).is_some_and(|n| n.starts_with(prefix) && n.ends_with(".yaml")))
        .collect();
    v.sort();
    v
}

#[test]
fn invalid_fixtures_name_their_culprits() {
    let files = fixture_files("invalid-");
    assert!(files.len() >= 15, "expected at least 15 invalid fixtures, found {}", files.len());
    let mut failures = Vec::new();
    for f in &files {
        let text = std::fs::read_to_string(f).expect("fixture");
        let expects: Vec<&str> = text.lines().filter_map(|l| l.strip_prefix("# expect: ")).collect();
        let at: Option<&str> = text.lines().find_map(|l| l.strip_prefix("# at: "));
        assert!(!expects.is_empty(), "{} has no `# expect:` line", f.display());
        let msg = match load(f, &[], eventpro_operators::registry()) {
            Ok(_) => {
                failures.push(format!("{}: validated but should fail", f.display()));
                continue;
            }
            Err(d) => d.to_string(),
        };
        for e in &expects {
            if !msg.contains(e) {
                failures.push(format!("{}: message lacks `{e}`:\n{msg}", f.display()));
            }
        }
        if let Some(at) = at {
            let name = f.file_name().and_then(|n| n.to_str()).unwrap_or_default();
            if !msg.contains(&format!("{name}:{at}:")) {
                failures.push(format!("{}: message not located at {at}:\n{msg}", f.display()));
            }
        }
        assert!(msg.contains("nothing was run"), "{msg}");
    }
    assert!(failures.is_empty(), "{}", failures.join("\n\n"));
}

#[test]
fn valid_fixtures_validate() {
    let files = fixture_files("valid-");
    assert!(files.len() >= 3);
    for f in files {
        if let Err(d) = load(&f, &[], eventpro_operators::registry()) {
            panic!("{}:\n{d}", f.display());
        }
    }
}

#[test]
fn sweep_expands_grid_times_repeats_with_seeds() {
    let e = load(&fixtures().join("valid-sweep.yaml"), &[], eventpro_operators::registry()).expect("valid");
    let names: Vec<&str> = e.trials.iter().map(|t| t.name.as_str()).collect();
    assert_eq!(names.len(), 6);
    assert_eq!(names[0], "rate.window_us=1000,repeat=0");
    assert_eq!(names[5], "rate.window_us=5000,repeat=1");
    let seeds: Vec<i64> = e.trials.iter().map(|t| t.doc.get("seed").and_then(|s| s.as_i64()).unwrap_or(-1)).collect();
    assert_eq!(seeds, vec![10, 11, 10, 11, 10, 11]);
}

#[test]
fn extends_and_set_override_the_base() {
    let e = load(&fixtures().join("valid-extends.yaml"), &[], eventpro_operators::registry()).expect("valid");
    let doc = &e.trials[0].doc;
    assert_eq!(doc.get("name").and_then(|n| n.as_str()), Some("extended"));
    let rate =
        doc.get("nodes").and_then(|n| n.as_seq()).and_then(|n| n.iter().find(|n| n.get("id").and_then(|i| i.as_str()) == Some("rate")));
    let window = rate.and_then(|r| r.get("params")).and_then(|p| p.get("window_us")).and_then(|w| w.as_i64());
    assert_eq!(window, Some(2500));
    // Command-line sets come last and win.
    let set = vec![("rate.window_us".to_string(), eventpro_graph::yaml::Yaml::parse_value("700", "--set").expect("yaml"))];
    let e = load(&fixtures().join("valid-extends.yaml"), &set, eventpro_operators::registry()).expect("valid");
    let doc = &e.trials[0].doc;
    let rate =
        doc.get("nodes").and_then(|n| n.as_seq()).and_then(|n| n.iter().find(|n| n.get("id").and_then(|i| i.as_str()) == Some("rate")));
    assert_eq!(rate.and_then(|r| r.get("params")).and_then(|p| p.get("window_us")).and_then(|w| w.as_i64()), Some(700));
}

#[test]
fn every_experiment_validates() {
    // Simulated experiments need no data; the examples read ../shared/data.
    let with_data = crate::support::shared_data().is_some();
    if !with_data {
        println!("SKIP: experiments/examples read ../shared/data, which is absent; validating the rest");
    }
    // Localization graphs read a trained model (models/, made by `just models` or
    // paper-figures): validate them against a tiny one trained here.
    let models = crate::support::temp_dir("validate-model");
    let o = crate::support::eventpro(&[
        "train-lstm",
        "--flights",
        "1",
        "--validation",
        "1",
        "--epochs",
        "1",
        "--hidden",
        "4",
        "--altitude",
        "5:5",
        "--out",
        models.to_str().expect("utf8"),
    ]);
    assert!(o.status.success(), "{}", crate::support::text(&o));
    let model = models.join("lstm.json");
    // The model-based nodes of the localization graphs: with or without the take-off filter.
    let sets_for = |nodes: &[&str]| -> Vec<(String, eventpro_graph::yaml::Yaml)> {
        nodes
            .iter()
            .map(|node| {
                let value = eventpro_graph::yaml::Yaml::parse_value(&format!("\"{}\"", model.display()), "test").expect("yaml");
                (format!("{node}.model_file"), value)
            })
            .collect()
    };
    let model_sets = [sets_for(&["ekf", "lstm"]), sets_for(&["ekf", "ekf_takeoff", "lstm"])];
    let root = crate::support::repo().join("experiments");
    let mut stack = vec![root];
    let mut n = 0;
    while let Some(dir) = stack.pop() {
        for e in std::fs::read_dir(&dir).expect("dir").flatten() {
            let p = e.path();
            if p.is_dir() {
                if with_data || p.file_name().is_none_or(|n| n != "examples") {
                    stack.push(p);
                }
            } else if p.extension().is_some_and(|x| x == "yaml") {
                n += 1;
                let loaded = load(&p, &[], eventpro_operators::registry()).or_else(|d| {
                    if !d.to_string().contains("model_file") {
                        return Err(d);
                    }
                    let mut tried = model_sets.iter().map(|sets| load(&p, sets, eventpro_operators::registry()));
                    let first = tried.next().expect("a set");
                    first.or_else(|d| tried.find(Result::is_ok).unwrap_or(Err(d)))
                });
                if let Err(d) = loaded {
                    panic!("{}:\n{d}", p.display());
                }
            }
        }
    }
    assert!(n >= 3);
}

/// Graph files and simulator configs damaged 57 ways each (cuts, bit flips, random bytes, a
/// scrambled head; seeded): loading never panics nor hangs, and every graph problem is
/// located (`file:line:col`).
#[test]
fn damaged_graphs_and_configs_never_panic_and_errors_are_located() {
    let dir = crate::support::temp_dir("hostile-yaml");
    let mut sources = fixture_files("");
    for g in ["experiments/quickstart.yaml", "experiments/cer/indoor.yaml", "experiments/paper/fig14_overall.yaml"] {
        sources.push(crate::support::repo().join(g));
    }
    let located = |line: &str| {
        let mut parts = line.trim_start_matches("error: ").split(':');
        parts.next().is_some() && parts.next().is_some_and(|l| l.trim().parse::<u64>().is_ok())
    };
    let (mut cases, mut errors) = (0usize, 0usize);
    for (n, source) in sources.iter().enumerate() {
        let original = std::fs::read(source).expect("graph file");
        let name = source.file_name().expect("name").to_owned();
        for damaged in eventpro_events::hostile::damaged_copies(&original, 0x9e37_79b9 ^ n as u64) {
            let path = dir.join(&name);
            std::fs::write(&path, &damaged.bytes).expect("write");
            cases += 1;
            let started = std::time::Instant::now();
            let result =
                std::panic::catch_unwind(|| load(&path, &[], eventpro_operators::registry()).map(|_| ()).map_err(|d| d.to_string()));
            let what = format!("{}, {}", source.display(), damaged.what);
            assert!(started.elapsed().as_secs() < 10, "{what}: loading took {:?}", started.elapsed());
            match result {
                Err(_) => panic!("{what}: loading panicked"),
                Ok(Err(message)) => {
                    errors += 1;
                    for line in message.lines().filter(|l| l.starts_with("error: ")) {
                        assert!(located(line), "{what}: an unlocated problem: {line}");
                    }
                }
                Ok(Ok(())) => {}
            }
        }
    }
    // The simulator's and the flight simulator's configs, parsed and checked as `eventpro sim`
    // and `eventpro flight` do.
    let configs = [
        "scene: drone\npropellers: 4\ndistance_m: 12\nrpm: 4200\nview_angle_deg: 20\nlux: 100\nbackground_rate_hz: 5\nduration_s: 0.3\n",
        "mission: spiral\naltitude_m: 30\nloops: 2\nwind: { speed_mps: 2, turbulence: true }\ngps: consumer\nmass_variation: 0.05\n",
    ];
    for (n, config) in configs.iter().enumerate() {
        for damaged in eventpro_events::hostile::damaged_copies(config.as_bytes(), 0x51ed ^ n as u64) {
            cases += 1;
            let text = String::from_utf8_lossy(&damaged.bytes).into_owned();
            let result = std::panic::catch_unwind(|| {
                let Ok(yaml) = eventpro_graph::yaml::Yaml::parse(&text, "config.yaml") else { return };
                if n == 0 {
                    if let Ok(p) = eventpro_graph::yaml::from_yaml::<eventpro_sim::SimParams>(&yaml) {
                        let _ = p.resolved(|p| p.to_path_buf());
                    }
                } else if let Ok(p) = eventpro_graph::yaml::from_yaml::<eventpro_flight::FlightParams>(&yaml) {
                    let _ = p.check();
                }
            });
            assert!(result.is_ok(), "config {n}, {}: parsing panicked on {text:?}", damaged.what);
        }
    }
    println!("{cases} damaged graph files and configs loaded, {errors} graph errors, all located; none panicked");
}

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
    let model_sets: Vec<(String, eventpro_graph::yaml::Yaml)> = ["ekf", "lstm"]
        .iter()
        .map(|node| {
            let value = eventpro_graph::yaml::Yaml::parse_value(&format!("\"{}\"", model.display()), "test").expect("yaml");
            (format!("{node}.model_file"), value)
        })
        .collect();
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
                    if d.to_string().contains("model_file") { load(&p, &model_sets, eventpro_operators::registry()) } else { Err(d) }
                });
                if let Err(d) = loaded {
                    panic!("{}:\n{d}", p.display());
                }
            }
        }
    }
    assert!(n >= 3);
}

//! `extends`, `set` and `sweep`: one graph file expands into the trials it describes. This is
//! the ablation mechanism: an ablation is a short file extending a base graph.
//!
//! Rules. `extends: base.yaml` (relative to the file) loads the base first; the file's
//! top-level keys replace the base's, except `nodes`, which merge by `id` (a node map is
//! deep-merged into the base node of the same id; new ids are appended). `set` paths are
//! `node.param` (or `node.params.param.sub`), `node.op` to swap a component, `node.params` /
//! `node.inputs` to replace a node's whole params or inputs map, or a run setting
//! (`seed`, `duration_s`, `pace`, `queue`, `name`, `out`). `sweep` maps paths to value lists;
//! its grid (in file order) times `repeats` gives the trials; repeat `r` runs with seed
//! `seed + r`. `cases` maps case names to `set`-style maps, for settings that must change
//! together (a scene and its segmentation, say); each case multiplies the grid, and its
//! trials are named `case=<name>,...`.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use crate::diag::{Diagnostic, Diagnostics};
use crate::yaml::{Key, Span, Yaml, YamlKind};

/// Settings a `set`/`sweep` path may name directly.
pub const RUN_SETTINGS: &[&str] = &["name", "seed", "pace", "duration_s", "queue", "out", "description"];

/// One fully resolved graph to run.
#[derive(Clone, Debug)]
pub struct Trial {
    /// Directory name under `runs/<graph name>/`: `default`, or `path=value,...,repeat=r`.
    pub name: String,
    pub doc: Yaml,
    /// The sweep point of this trial, as `(path, value)`.
    pub point: Vec<(String, Yaml)>,
    pub repeat: u32,
}

/// A graph file with `extends` and `set` applied, and its sweep.
#[derive(Clone, Debug)]
pub struct Composed {
    pub file: PathBuf,
    pub doc: Yaml,
    pub sweep: Vec<(Key, Vec<Yaml>)>,
    /// Named groups of settings; empty: one unnamed case.
    pub cases: Vec<(Key, Vec<(Key, Yaml)>)>,
    pub repeats: u32,
}

fn read(path: &Path, span: Option<&Span>) -> Result<Yaml, Diagnostics> {
    let text = std::fs::read_to_string(path).map_err(|e| {
        let at = span.cloned().unwrap_or_else(|| Span::new(Arc::from(path.display().to_string()), 0, 0));
        Diagnostics::from(Diagnostic::new(&at, format!("cannot read `{}`: {e}", path.display())))
    })?;
    Yaml::parse(&text, &path.display().to_string()).map_err(|e| Diagnostics::from(Diagnostic::new(&e.span, e.message)))
}

/// Loads `path`, resolving `extends` recursively and applying the file's `set` plus `extra`
/// (command-line) sets.
pub fn compose(path: &Path, extra: &[(String, Yaml)]) -> Result<Composed, Diagnostics> {
    let mut stack = Vec::new();
    let mut composed = load(path, None, &mut stack)?;
    let mut diags = Diagnostics::default();
    for (p, value) in extra {
        let key = Key { name: p.clone(), span: value.span.clone() };
        if p == "repeats" {
            // The trial count, not a graph setting: what a quick profile changes.
            match value.as_i64() {
                Some(n) if (1..=100_000).contains(&n) => composed.repeats = n as u32,
                _ => diags.push(Diagnostic::new(
                    &value.span,
                    format!("`repeats`: expected an integer from 1 to 100000, found {}", value.display_short()),
                )),
            }
            continue;
        }
        if let Err(d) = apply_set(&mut composed.doc, &key, value.clone()) {
            diags.push(d);
        }
    }
    diags.into_result(composed)
}

fn load(path: &Path, from: Option<&Span>, stack: &mut Vec<PathBuf>) -> Result<Composed, Diagnostics> {
    let canonical = path.canonicalize().unwrap_or_else(|_| path.to_path_buf());
    if stack.contains(&canonical) {
        let at = from.cloned().unwrap_or_else(Span::unknown);
        let chain: Vec<String> = stack.iter().map(|p| p.display().to_string()).collect();
        return Err(Diagnostic::new(&at, format!("`extends` cycle: {} -> {}", chain.join(" -> "), path.display())).into());
    }
    stack.push(canonical);
    let mut doc = read(path, from)?;
    let mut diags = Diagnostics::default();
    if !matches!(doc.kind, YamlKind::Map(_)) {
        return Err(Diagnostic::new(&doc.span, format!("a graph file is a mapping, found {}", doc.type_name())).into());
    }
    let take = |doc: &mut Yaml, key: &str| -> Option<(Key, Yaml)> {
        let YamlKind::Map(entries) = &mut doc.kind else { return None };
        let i = entries.iter().position(|(k, _)| k.name == key)?;
        Some(entries.remove(i))
    };
    let extends = take(&mut doc, "extends");
    let sets = take(&mut doc, "set");
    let sweep = take(&mut doc, "sweep");
    let cases = take(&mut doc, "cases");
    let repeats = take(&mut doc, "repeats");

    let mut composed = match extends {
        Some((key, value)) => match value.as_str() {
            Some(rel) => {
                let base_path = path.parent().unwrap_or(Path::new(".")).join(rel);
                let mut base = load(&base_path, Some(&value.span), stack)?;
                merge_graph(&mut base.doc, &doc);
                base.file = path.to_path_buf();
                base
            }
            None => {
                diags.push(Diagnostic::new(&value.span, format!("`extends` must be a file path, found {}", value.type_name())));
                let _ = key;
                Composed { file: path.to_path_buf(), doc, sweep: Vec::new(), cases: Vec::new(), repeats: 1 }
            }
        },
        None => Composed { file: path.to_path_buf(), doc, sweep: Vec::new(), cases: Vec::new(), repeats: 1 },
    };
    if let Some((_, sets)) = sets {
        match sets.as_map() {
            Some(entries) => {
                for (k, v) in entries {
                    if let Err(d) = apply_set(&mut composed.doc, k, v.clone()) {
                        diags.push(d);
                    }
                }
            }
            None => diags.push(Diagnostic::new(
                &sets.span,
                "`set` must map `node.param` paths to values, e.g. `set: { speed.objective: variance }`",
            )),
        }
    }
    if let Some((_, sweep)) = sweep {
        match sweep.as_map() {
            Some(entries) => {
                composed.sweep.clear();
                for (k, v) in entries {
                    match v.as_seq() {
                        Some(values) if !values.is_empty() => composed.sweep.push((k.clone(), values.to_vec())),
                        _ => diags.push(Diagnostic::new(
                            &v.span,
                            format!("sweep `{}`: expected a non-empty list of values, found {}", k.name, v.display_short()),
                        )),
                    }
                }
            }
            None => diags.push(Diagnostic::new(&sweep.span, "`sweep` must map paths to lists of values")),
        }
    }
    if let Some((_, cases)) = cases {
        match cases.as_map() {
            Some(entries) if !entries.is_empty() => {
                composed.cases.clear();
                for (name, sets) in entries {
                    match sets.as_map() {
                        Some(sets) => composed.cases.push((name.clone(), sets.to_vec())),
                        None => diags.push(Diagnostic::new(
                            &sets.span,
                            format!("case `{}`: expected a map of `node.param` paths to values, found {}", name.name, sets.display_short()),
                        )),
                    }
                }
            }
            _ => diags.push(Diagnostic::new(&cases.span, "`cases` must map case names to maps of `node.param` paths to values")),
        }
    }
    if let Some((_, r)) = repeats {
        match r.as_i64() {
            Some(n) if (1..=100_000).contains(&n) => composed.repeats = n as u32,
            _ => diags
                .push(Diagnostic::new(&r.span, format!("`repeats`: expected an integer from 1 to 100000, found {}", r.display_short()))),
        }
    }
    stack.pop();
    diags.into_result(composed)
}

/// Overlays `child` on `base`: top-level keys replace, `nodes` merge by id.
fn merge_graph(base: &mut Yaml, child: &Yaml) {
    let Some(entries) = child.as_map() else { return };
    for (key, value) in entries {
        if key.name == "nodes"
            && let (Some(base_nodes), Some(child_nodes)) = (base.get_mut("nodes"), value.as_seq())
            && let YamlKind::Seq(list) = &mut base_nodes.kind
        {
            for node in child_nodes {
                let id = node.get("id").and_then(Yaml::as_str);
                match list.iter_mut().find(|n| id.is_some() && n.get("id").and_then(Yaml::as_str) == id) {
                    Some(existing) => existing.merge_from(node),
                    None => list.push(node.clone()),
                }
            }
            continue;
        }
        base.insert(key.clone(), value.clone());
    }
}

/// Applies one `path: value` override.
pub fn apply_set(doc: &mut Yaml, key: &Key, value: Yaml) -> Result<(), Diagnostic> {
    let parts: Vec<&str> = key.name.split('.').collect();
    if parts.len() == 1 {
        if RUN_SETTINGS.contains(&parts[0]) {
            doc.insert(Key { name: parts[0].to_string(), span: key.span.clone() }, value);
            return Ok(());
        }
        return Err(Diagnostic::new(
            &key.span,
            format!(
                "`{}`: expected `node.param`, `node.op`, `node.params`, `node.inputs` or a run setting ({})",
                key.name,
                RUN_SETTINGS.join(", ")
            ),
        ));
    }
    let node_ids: Vec<String> =
        doc.get("nodes").and_then(Yaml::as_seq).unwrap_or(&[]).iter().filter_map(|n| n.get("id")?.as_str().map(String::from)).collect();
    let Some(YamlKind::Seq(nodes)) = doc.get_mut("nodes").map(|n| &mut n.kind) else {
        return Err(Diagnostic::new(&key.span, format!("`{}`: the graph has no `nodes` list", key.name)));
    };
    let Some(node) = nodes.iter_mut().find(|n| n.get("id").and_then(Yaml::as_str) == Some(parts[0])) else {
        return Err(Diagnostic::new(&key.span, format!("`{}`: no node `{}` — nodes are: {}", key.name, parts[0], node_ids.join(", "))));
    };
    let mut rest = &parts[1..];
    if rest == ["op"] {
        node.insert(Key { name: "op".into(), span: key.span.clone() }, value);
        return Ok(());
    }
    if rest == ["inputs"] {
        // A whole inputs map: rewiring a node, e.g. after swapping its source for one with
        // other ports.
        if value.as_map().is_none() {
            return Err(Diagnostic::new(&key.span, format!("`{}`: expected a map of inputs, found {}", key.name, value.display_short())));
        }
        node.insert(Key { name: "inputs".into(), span: key.span.clone() }, value);
        return Ok(());
    }
    if rest == ["params"] {
        // A whole params map: what swapping `op` for one with other params needs.
        if value.as_map().is_none() {
            return Err(Diagnostic::new(&key.span, format!("`{}`: expected a map of params, found {}", key.name, value.display_short())));
        }
        node.insert(Key { name: "params".into(), span: key.span.clone() }, value);
        return Ok(());
    }
    if rest.first() == Some(&"params") {
        rest = &rest[1..];
    }
    if rest.is_empty() || rest.iter().any(|p| p.is_empty()) {
        return Err(Diagnostic::new(&key.span, format!("`{}`: expected `node.param`", key.name)));
    }
    if node.get("params").is_none() {
        node.insert(Key { name: "params".into(), span: key.span.clone() }, Yaml::new(YamlKind::Map(Vec::new()), key.span.clone()));
    }
    let mut target = node.get_mut("params").ok_or_else(|| Diagnostic::new(&key.span, "no params"))?;
    for (i, part) in rest.iter().enumerate() {
        if i + 1 == rest.len() {
            target.insert(Key { name: part.to_string(), span: key.span.clone() }, value);
            return Ok(());
        }
        if target.get(part).is_none_or(|t| t.as_map().is_none()) {
            target.insert(Key { name: part.to_string(), span: key.span.clone() }, Yaml::new(YamlKind::Map(Vec::new()), key.span.clone()));
        }
        target = target.get_mut(part).ok_or_else(|| Diagnostic::new(&key.span, "unreachable"))?;
    }
    Ok(())
}

/// Expands the sweep grid and repeats into trials.
pub fn trials(c: &Composed) -> Result<Vec<Trial>, Diagnostics> {
    let mut points: Vec<Vec<(Key, Yaml)>> = vec![Vec::new()];
    for (key, values) in &c.sweep {
        points = points
            .into_iter()
            .flat_map(|p| {
                values.iter().map(move |v| {
                    let mut q = p.clone();
                    q.push((key.clone(), v.clone()));
                    q
                })
            })
            .collect();
    }
    let base_seed = c.doc.get("seed").and_then(Yaml::as_i64).unwrap_or(0);
    let mut diags = Diagnostics::default();
    let mut out = Vec::new();
    let unnamed = [(Key { name: String::new(), span: c.doc.span.clone() }, Vec::new())];
    let cases: &[(Key, Vec<(Key, Yaml)>)] = if c.cases.is_empty() { &unnamed } else { &c.cases };
    for (case, sets) in cases {
        for point in &points {
            for repeat in 0..c.repeats {
                let mut doc = c.doc.clone();
                for (k, v) in sets.iter().chain(point) {
                    if let Err(d) = apply_set(&mut doc, k, v.clone()) {
                        diags.push(d);
                    }
                }
                if c.repeats > 1 {
                    let span = doc.get("seed").map_or_else(|| doc.span.clone(), |s| s.span.clone());
                    doc.insert(Key { name: "seed".into(), span: span.clone() }, Yaml::new(YamlKind::Int(base_seed + repeat as i64), span));
                }
                let mut parts: Vec<String> = Vec::new();
                let mut labelled: Vec<(String, Yaml)> = Vec::new();
                if !case.name.is_empty() {
                    parts.push(format!("case={}", trial_value(&Yaml::new(YamlKind::Str(case.name.clone()), case.span.clone()))));
                    labelled.push(("case".into(), Yaml::new(YamlKind::Str(case.name.clone()), case.span.clone())));
                }
                parts.extend(point.iter().map(|(k, v)| format!("{}={}", k.name, trial_value(v))));
                labelled.extend(point.iter().map(|(k, v)| (k.name.clone(), v.clone())));
                if c.repeats > 1 {
                    parts.push(format!("repeat={repeat}"));
                }
                let name = if parts.is_empty() { "default".to_string() } else { parts.join(",") };
                out.push(Trial { name, doc, point: labelled, repeat });
            }
        }
    }
    diags.0.dedup();
    diags.into_result(out)
}

/// A value as it appears in a trial directory name: no slashes or spaces.
fn trial_value(v: &Yaml) -> String {
    let s = match &v.kind {
        YamlKind::Str(s) => s.clone(),
        _ => v.display_short(),
    };
    s.chars().map(|c| if c.is_alphanumeric() || "._-+=".contains(c) { c } else { '_' }).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn set_params_replaces_the_whole_map_and_rejects_a_scalar() {
        let mut doc = Yaml::parse("nodes:\n  - { id: speed, op: cmax.rotation, params: { blades: 2, rpm_range: [1, 2] } }\n", "g.yaml")
            .expect("yaml");
        let key = |name: &str| Key { name: name.into(), span: Span::unknown() };
        apply_set(&mut doc, &key("speed.op"), Yaml::parse_value("baseline.eeppr", "set").expect("v")).expect("op");
        apply_set(&mut doc, &key("speed.params"), Yaml::parse_value("{ blades: 3 }", "set").expect("v")).expect("params");
        let node = &doc.get("nodes").and_then(Yaml::as_seq).expect("nodes")[0];
        assert_eq!(node.get("op").and_then(Yaml::as_str), Some("baseline.eeppr"));
        let params = node.get("params").and_then(Yaml::as_map).expect("params");
        assert_eq!(params.len(), 1, "rpm_range is gone");
        assert_eq!(node.get("params").and_then(|p| p.get("blades")).and_then(Yaml::as_i64), Some(3));
        let err = apply_set(&mut doc, &key("speed.params"), Yaml::parse_value("3", "set").expect("v")).expect_err("scalar");
        assert!(err.to_string().contains("expected a map of params"), "{err}");
    }

    #[test]
    fn set_inputs_rewires_a_node_and_rejects_a_scalar() {
        let mut doc =
            Yaml::parse("nodes:\n  - { id: viz, op: sink.rerun, inputs: { events: cam.events, images: speed.images } }\n", "g.yaml")
                .expect("yaml");
        let key = Key { name: "viz.inputs".into(), span: Span::unknown() };
        apply_set(&mut doc, &key, Yaml::parse_value("{ events: cam.events }", "set").expect("v")).expect("inputs");
        let inputs = doc.get("nodes").and_then(Yaml::as_seq).expect("nodes")[0].get("inputs").and_then(Yaml::as_map).expect("inputs");
        assert_eq!(inputs.len(), 1, "images is gone");
        let err = apply_set(&mut doc, &key, Yaml::parse_value("cam.events", "set").expect("v")).expect_err("scalar");
        assert!(err.to_string().contains("expected a map of inputs"), "{err}");
    }
}

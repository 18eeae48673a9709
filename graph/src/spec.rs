//! The graph file's top-level structure, parsed from the YAML tree with every problem located.

use std::path::PathBuf;

use crate::diag::{Diagnostic, Diagnostics};
use crate::yaml::{Span, Yaml, YamlKind};

/// `max` streams as fast as the operators go; `realtime` paces sources at sensor speed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Pace {
    Max,
    Realtime,
}

pub const DEFAULT_QUEUE: usize = 64;

#[derive(Clone, Debug)]
pub struct GraphSpec {
    pub name: String,
    pub description: Option<String>,
    pub seed: u64,
    pub pace: Pace,
    pub duration_s: Option<f64>,
    pub queue: usize,
    pub out: Option<PathBuf>,
    pub nodes: Vec<NodeSpec>,
    /// Directory that relative paths in params are resolved against.
    pub base_dir: PathBuf,
}

#[derive(Clone, Debug)]
pub struct NodeSpec {
    pub id: String,
    pub op: String,
    pub op_span: Span,
    pub params: Yaml,
    pub inputs: Vec<InputSpec>,
    pub span: Span,
}

#[derive(Clone, Debug)]
pub struct InputSpec {
    pub port: String,
    pub port_span: Span,
    pub from_node: String,
    pub from_port: String,
    pub from_span: Span,
    pub queue: Option<usize>,
}

const GRAPH_KEYS: &[&str] = &["name", "description", "seed", "pace", "duration_s", "queue", "out", "nodes"];
const NODE_KEYS: &[&str] = &["id", "op", "params", "inputs", "doc"];

fn unknown_key(span: &Span, what: &str, key: &str, expected: &[&str]) -> Diagnostic {
    let hint = crate::validate::hint(key, expected);
    Diagnostic::new(span, format!("unknown {what} `{key}`{hint} — expected one of: {}", expected.join(", ")))
}

fn expect_str<'a>(v: &'a Yaml, what: &str, diags: &mut Diagnostics) -> Option<&'a str> {
    let s = v.as_str();
    if s.is_none() {
        diags.push(Diagnostic::new(&v.span, format!("{what}: expected a string, found {} {}", v.type_name(), v.display_short())));
    }
    s
}

fn positive_int(v: &Yaml, what: &str, max: i64, diags: &mut Diagnostics) -> Option<i64> {
    match v.as_i64() {
        Some(n) if (1..=max).contains(&n) => Some(n),
        _ => {
            diags.push(Diagnostic::new(&v.span, format!("{what}: expected an integer from 1 to {max}, found {}", v.display_short())));
            None
        }
    }
}

/// Checks an id: letters, digits, `_` and `-` (a dot would make `node.port` ambiguous).
pub fn valid_id(id: &str) -> bool {
    !id.is_empty() && id.chars().all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
}

/// Parses a composed graph document.
pub fn parse(doc: &Yaml, base_dir: PathBuf) -> Result<GraphSpec, Diagnostics> {
    let mut d = Diagnostics::default();
    let mut spec = GraphSpec {
        name: String::new(),
        description: None,
        seed: 0,
        pace: Pace::Max,
        duration_s: None,
        queue: DEFAULT_QUEUE,
        out: None,
        nodes: Vec::new(),
        base_dir,
    };
    let Some(entries) = doc.as_map() else {
        return Err(Diagnostic::new(&doc.span, format!("a graph file is a mapping, found {}", doc.type_name())).into());
    };
    let mut have_nodes = false;
    for (key, v) in entries {
        match key.name.as_str() {
            "name" => {
                if let Some(s) = expect_str(v, "`name`", &mut d) {
                    if valid_id(s) {
                        spec.name = s.to_string();
                    } else {
                        d.push(Diagnostic::new(
                            &v.span,
                            format!("`name` `{s}`: expected letters, digits, `_` or `-` (it names the run directory)"),
                        ));
                    }
                }
            }
            "description" => spec.description = expect_str(v, "`description`", &mut d).map(String::from),
            "seed" => match v.as_i64() {
                Some(n) if n >= 0 => spec.seed = n as u64,
                _ => d.push(Diagnostic::new(&v.span, format!("`seed`: expected a non-negative integer, found {}", v.display_short()))),
            },
            "pace" => match v.as_str() {
                Some("max") => spec.pace = Pace::Max,
                Some("realtime") => spec.pace = Pace::Realtime,
                _ => d.push(Diagnostic::new(&v.span, format!("`pace`: expected `max` or `realtime`, found {}", v.display_short()))),
            },
            "duration_s" => match v.as_f64() {
                Some(s) if s > 0.0 && s.is_finite() => spec.duration_s = Some(s),
                _ if matches!(v.kind, YamlKind::Null) => {}
                _ => d.push(Diagnostic::new(
                    &v.span,
                    format!("`duration_s`: expected a positive number of seconds, found {}", v.display_short()),
                )),
            },
            "queue" => {
                if let Some(n) = positive_int(v, "`queue`", 1 << 20, &mut d) {
                    spec.queue = n as usize;
                }
            }
            "out" => spec.out = expect_str(v, "`out`", &mut d).map(PathBuf::from),
            "nodes" => {
                have_nodes = true;
                match v.as_seq() {
                    Some(items) => {
                        for item in items {
                            if let Some(n) = parse_node(item, &mut d) {
                                spec.nodes.push(n);
                            }
                        }
                    }
                    None => d.push(Diagnostic::new(&v.span, format!("`nodes`: expected a list of nodes, found {}", v.type_name()))),
                }
            }
            other => {
                d.push(unknown_key(&key.span, "graph key", other, &[GRAPH_KEYS, &["extends", "set", "sweep", "cases", "repeats"]].concat()))
            }
        }
    }
    if spec.name.is_empty() && !d.0.iter().any(|x| x.message.starts_with("`name`")) {
        d.push(Diagnostic::new(&doc.span, "missing `name`: every graph names its run directory"));
    }
    if !have_nodes {
        d.push(Diagnostic::new(&doc.span, "missing `nodes`: a graph needs at least a source and a sink"));
    }
    d.into_result(spec)
}

fn parse_node(item: &Yaml, d: &mut Diagnostics) -> Option<NodeSpec> {
    let Some(entries) = item.as_map() else {
        d.push(Diagnostic::new(&item.span, format!("a node is a mapping `{{id, op, params, inputs}}`, found {}", item.type_name())));
        return None;
    };
    let id = item.get("id").and_then(|v| expect_str(v, "node `id`", d)).map(String::from);
    let Some(id) = id else {
        if item.get("id").is_none() {
            // A misspelt key (`idd:`) is the likelier mistake: name it with a suggestion.
            let unknown: Vec<_> = entries.iter().filter(|(k, _)| !NODE_KEYS.contains(&k.name.as_str())).collect();
            for (key, _) in &unknown {
                d.push(unknown_key(&key.span, "node key", &key.name, NODE_KEYS));
            }
            let op = item.get("op").and_then(|v| v.as_str()).map_or(String::new(), |op| format!(" (op `{op}`)"));
            d.push(Diagnostic::new(&item.span, format!("node without `id`{op}")));
        }
        return None;
    };
    let id_span = item.get("id").map_or_else(|| item.span.clone(), |v| v.span.clone());
    if !valid_id(&id) {
        d.push(Diagnostic::new(&id_span, format!("node id `{id}`: expected letters, digits, `_` or `-`")).node(&id, None));
    }
    let mut node = NodeSpec {
        id: id.clone(),
        op: String::new(),
        op_span: item.span.clone(),
        params: Yaml::new(YamlKind::Map(Vec::new()), item.span.clone()),
        inputs: Vec::new(),
        span: item.span.clone(),
    };
    let mut have_op = false;
    for (key, v) in entries {
        match key.name.as_str() {
            "id" | "doc" => {}
            "op" => {
                have_op = true;
                if let Some(op) = expect_str(v, "`op`", d) {
                    node.op = op.to_string();
                    node.op_span = v.span.clone();
                }
            }
            "params" => match &v.kind {
                YamlKind::Map(_) => node.params = v.clone(),
                YamlKind::Null => {}
                _ => d.push(Diagnostic::new(&v.span, format!("`params`: expected a mapping, found {}", v.type_name())).node(&id, None)),
            },
            "inputs" => match v.as_map() {
                Some(ports) => {
                    for (port, src) in ports {
                        if let Some(input) = parse_input(&id, port.name.as_str(), &port.span, src, d) {
                            node.inputs.push(input);
                        }
                    }
                }
                None if matches!(v.kind, YamlKind::Null) => {}
                None => d.push(
                    Diagnostic::new(&v.span, format!("`inputs`: expected a mapping `port: node.port`, found {}", v.type_name()))
                        .node(&id, None),
                ),
            },
            other => d.push(unknown_key(&key.span, "node key", other, NODE_KEYS).node(&id, None)),
        }
    }
    if !have_op {
        d.push(Diagnostic::new(&item.span, "missing `op`").node(&id, None));
        return None;
    }
    Some(node)
}

fn parse_input(node: &str, port: &str, port_span: &Span, src: &Yaml, d: &mut Diagnostics) -> Option<InputSpec> {
    let item = format!("input `{port}`");
    let (text, span, queue) = match &src.kind {
        YamlKind::Str(s) => (s.as_str(), src.span.clone(), None),
        YamlKind::Map(_) => {
            for (k, _) in src.as_map().unwrap_or(&[]) {
                if k.name != "from" && k.name != "queue" {
                    d.push(unknown_key(&k.span, "input key", &k.name, &["from", "queue"]).node(node, None).item(item.clone()));
                }
            }
            let Some(from) = src.get("from") else {
                d.push(Diagnostic::new(&src.span, "missing `from: node.port`").node(node, None).item(item));
                return None;
            };
            let queue = src.get("queue").and_then(|q| positive_int(q, "`queue`", 1 << 20, d)).map(|q| q as usize);
            (expect_str(from, "`from`", d)?, from.span.clone(), queue)
        }
        _ => {
            d.push(
                Diagnostic::new(
                    &src.span,
                    format!("expected `node.port` or `{{from: node.port, queue: N}}`, found {}", src.display_short()),
                )
                .node(node, None)
                .item(item),
            );
            return None;
        }
    };
    let Some((from_node, from_port)) = text.split_once('.') else {
        d.push(Diagnostic::new(&span, format!("`{text}`: expected `node.port`, e.g. `cam.events`")).node(node, None).item(item));
        return None;
    };
    Some(InputSpec {
        port: port.to_string(),
        port_span: port_span.clone(),
        from_node: from_node.to_string(),
        from_port: from_port.to_string(),
        from_span: span,
        queue,
    })
}

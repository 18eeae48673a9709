//! Checks a parsed graph against the registry — ops, params, ports, types, cycles — and turns
//! it into a [`Plan`] of prepared operators. Every problem is reported, each located.

use std::collections::{BTreeMap, HashMap};

use crate::diag::{Diagnostic, Diagnostics};
use crate::registry::{OpSpec, PrepareContext, Prepared, Registry, Role};
use crate::spec::{GraphSpec, NodeSpec};
use crate::yaml::{Span, Yaml};

/// A validated node, ready to build.
pub struct PlannedNode {
    pub id: String,
    pub op: &'static OpSpec,
    pub prepared: Prepared,
}

/// A validated edge: output `from_port` of node `from` feeds input `to_port` of node `to`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Edge {
    pub from: usize,
    pub from_port: usize,
    pub to: usize,
    pub to_port: usize,
    pub queue: usize,
}

/// A graph checked once into typed structures: nodes in topological order, edges by index.
pub struct Plan {
    pub spec: GraphSpec,
    pub nodes: Vec<PlannedNode>,
    pub edges: Vec<Edge>,
}

impl Plan {
    /// Resolved params of each node (defaults filled), keyed by node id.
    pub fn resolved_params(&self) -> BTreeMap<String, serde_json::Value> {
        self.nodes.iter().map(|n| (n.id.clone(), n.prepared.resolved.clone())).collect()
    }
}

fn span_of_field(params: &Yaml, field: &str) -> Option<Span> {
    let mut cur = params;
    let mut span = None;
    for part in field.split('.') {
        if let Some(seq) = cur.as_seq() {
            cur = seq.get(part.parse::<usize>().ok()?)?;
            span = Some(cur.span.clone());
        } else {
            cur = cur.get(part)?;
            span = Some(cur.span.clone());
        }
    }
    span
}

fn did_you_mean<'a>(name: &str, options: impl IntoIterator<Item = &'a str>) -> Option<&'a str> {
    options.into_iter().map(|o| (strsim::levenshtein(name, o), o)).filter(|(d, _)| *d <= 2).min().map(|(_, o)| o)
}

pub(crate) fn hint(name: &str, options: &[&str]) -> String {
    did_you_mean(name, options.iter().copied()).map(|s| format!(" (did you mean `{s}`?)")).unwrap_or_default()
}

/// Validates `spec` into a plan, or reports every problem found.
pub fn validate(spec: GraphSpec, registry: &'static Registry) -> Result<Plan, Diagnostics> {
    let mut d = Diagnostics::default();

    // Ids and ops.
    let mut index: HashMap<&str, usize> = HashMap::new();
    let mut ops: Vec<Option<&'static OpSpec>> = Vec::new();
    for (i, n) in spec.nodes.iter().enumerate() {
        if let Some(&first) = index.get(n.id.as_str()) {
            d.push(
                Diagnostic::new(&n.span, format!("duplicate node id `{}` (first defined at {})", n.id, spec.nodes[first].span))
                    .node(&n.id, None),
            );
        } else {
            index.insert(&n.id, i);
        }
        let op = registry.get(&n.op);
        if op.is_none() {
            let names = registry.names();
            d.push(
                Diagnostic::new(&n.op_span, format!("unknown op `{}`{} — known ops: {}", n.op, hint(&n.op, &names), names.join(", ")))
                    .node(&n.id, None),
            );
        }
        ops.push(op);
    }

    // Params.
    let mut prepared: Vec<Option<Prepared>> = Vec::new();
    for (n, op) in spec.nodes.iter().zip(&ops) {
        let Some(op) = op else {
            prepared.push(None);
            continue;
        };
        let ctx = PrepareContext { base_dir: spec.base_dir.clone(), params: n.params.clone() };
        prepared.push(prepare_params(n, op, &ctx, &mut d));
    }

    // Ports and edges.
    let mut edges = Vec::new();
    for (to, n) in spec.nodes.iter().enumerate() {
        let Some(op) = ops[to] else { continue };
        let node_diag = |span: &Span, msg: String| Diagnostic::new(span, msg).node(&n.id, Some(op.name));
        if op.role == Role::Source && !n.inputs.is_empty() {
            d.push(node_diag(&n.inputs[0].port_span, format!("`{}` is a source and takes no inputs", op.name)));
            continue;
        }
        let mut seen: HashMap<&str, &Span> = HashMap::new();
        for input in &n.inputs {
            let item = format!("input `{}`", input.port);
            if let Some(first) = seen.insert(&input.port, &input.port_span) {
                d.push(node_diag(&input.port_span, format!("connected twice (first at {first})")).item(item.clone()));
                continue;
            }
            let Some((to_port, in_spec)) = op.input(&input.port) else {
                let names: Vec<&str> = op.inputs.iter().map(|p| p.name).collect();
                d.push(node_diag(
                    &input.port_span,
                    format!("`{}` has no input `{}`{} — inputs: {}", op.name, input.port, hint(&input.port, &names), list_or_none(&names)),
                ));
                continue;
            };
            let Some(&from) = index.get(input.from_node.as_str()) else {
                let ids: Vec<&str> = spec.nodes.iter().map(|m| m.id.as_str()).collect();
                d.push(
                    node_diag(
                        &input.from_span,
                        format!(
                            "`{}.{}` does not exist: no node `{}`{} — nodes: {}",
                            input.from_node,
                            input.from_port,
                            input.from_node,
                            hint(&input.from_node, &ids),
                            ids.join(", ")
                        ),
                    )
                    .item(item),
                );
                continue;
            };
            let Some(from_op) = ops[from] else { continue };
            let Some((from_port, out_spec)) = from_op.output(&input.from_port) else {
                let names: Vec<&str> = from_op.outputs.iter().map(|p| p.name).collect();
                d.push(
                    node_diag(
                        &input.from_span,
                        format!(
                            "`{}.{}` does not exist{} — `{}` ({}) has outputs: {}",
                            input.from_node,
                            input.from_port,
                            hint(&input.from_port, &names),
                            input.from_node,
                            from_op.name,
                            list_or_none(&names)
                        ),
                    )
                    .item(item),
                );
                continue;
            };
            if !in_spec.ty.accepts(out_spec.ty) {
                d.push(
                    node_diag(
                        &input.from_span,
                        format!(
                            "type mismatch: `{}.{}` carries {} but `{}` expects {}",
                            input.from_node, input.from_port, out_spec.ty, input.port, in_spec.ty
                        ),
                    )
                    .item(item),
                );
                continue;
            }
            edges.push(Edge { from, from_port, to, to_port, queue: input.queue.unwrap_or(spec.queue) });
        }
        for p in op.inputs.iter().filter(|p| !p.optional) {
            if !n.inputs.iter().any(|i| i.port == p.name) {
                d.push(node_diag(
                    &n.span,
                    format!("input `{}` ({}) is not connected: add `inputs: {{ {}: node.port }}`", p.name, p.ty, p.name),
                ));
            }
        }
    }
    // Outputs that go nowhere make a transform dead weight.
    for (i, n) in spec.nodes.iter().enumerate() {
        if let Some(op) = ops[i]
            && op.role == Role::Transform
            && !edges.iter().any(|e| e.from == i)
            && d.0.iter().all(|x| x.node.as_ref().is_none_or(|(id, _)| id != &n.id))
        {
            let outs: Vec<&str> = op.outputs.iter().map(|p| p.name).collect();
            d.push(
                Diagnostic::new(
                    &n.span,
                    format!("no output of this node is connected (outputs: {}): connect it or remove it", outs.join(", ")),
                )
                .node(&n.id, Some(op.name)),
            );
        }
    }
    if !spec.nodes.is_empty() && ops.iter().flatten().all(|op| op.role != Role::Sink) && ops.iter().all(Option::is_some) {
        d.push(Diagnostic::new(&spec.nodes[0].span, "the graph has no sink (`sink.*`): nothing would be written"));
    }
    if !spec.nodes.is_empty() && ops.iter().flatten().all(|op| op.role != Role::Source) && ops.iter().all(Option::is_some) {
        d.push(Diagnostic::new(&spec.nodes[0].span, "the graph has no source (`source.*` or `sim.*`): nothing would flow"));
    }

    let order = topological_order(spec.nodes.len(), &edges);
    if order.len() < spec.nodes.len() {
        let in_cycle: Vec<&str> =
            nodes_on_cycles(spec.nodes.len(), &edges, &order).into_iter().map(|i| spec.nodes[i].id.as_str()).collect();
        let first = spec.nodes.iter().find(|n| in_cycle.contains(&n.id.as_str())).map_or_else(Span::unknown, |n| n.span.clone());
        d.push(Diagnostic::new(&first, format!("cycle: nodes {} feed each other; a graph must be acyclic", in_cycle.join(", "))));
    }
    d.into_result(())?;

    // Reorder topologically.
    let mut position = vec![0; spec.nodes.len()];
    for (pos, &i) in order.iter().enumerate() {
        position[i] = pos;
    }
    let mut slots: Vec<Option<PlannedNode>> = spec
        .nodes
        .iter()
        .zip(ops)
        .zip(prepared)
        .map(|((n, op), p)| match (op, p) {
            (Some(op), Some(prepared)) => Some(PlannedNode { id: n.id.clone(), op, prepared }),
            _ => None,
        })
        .collect();
    let nodes: Vec<PlannedNode> = order.iter().filter_map(|&i| slots[i].take()).collect();
    let edges = edges.into_iter().map(|e| Edge { from: position[e.from], to: position[e.to], ..e }).collect();
    Ok(Plan { spec, nodes, edges })
}

fn list_or_none(names: &[&str]) -> String {
    if names.is_empty() { "(none)".into() } else { names.join(", ") }
}

fn prepare_params(n: &NodeSpec, op: &'static OpSpec, ctx: &PrepareContext, d: &mut Diagnostics) -> Option<Prepared> {
    let known = op.param_names();
    let mut unknown = false;
    for (key, _) in n.params.as_map().unwrap_or(&[]) {
        if !known.iter().any(|k| k == &key.name) {
            unknown = true;
            let names: Vec<&str> = known.iter().map(String::as_str).collect();
            d.push(
                Diagnostic::new(
                    &key.span,
                    format!("unknown parameter `{}`{} — expected one of: {}", key.name, hint(&key.name, &names), list_or_none(&names)),
                )
                .node(&n.id, Some(op.name)),
            );
        }
    }
    if unknown {
        return None;
    }
    match (op.prepare)(&n.params, ctx) {
        Ok(p) => Some(p),
        Err(problems) => {
            for p in problems {
                let span = p
                    .span
                    .clone()
                    .or_else(|| p.field.as_deref().and_then(|f| span_of_field(&n.params, f)))
                    .unwrap_or_else(|| n.params.span.clone());
                let mut diag = Diagnostic::new(&span, p.message).node(&n.id, Some(op.name));
                if let Some(f) = &p.field {
                    diag = diag.item(format!("parameter `{f}`"));
                }
                d.push(diag);
            }
            None
        }
    }
}

/// Nodes Kahn's algorithm could not order, minus those merely downstream of a cycle.
fn nodes_on_cycles(n: usize, edges: &[Edge], ordered: &[usize]) -> Vec<usize> {
    let mut left: Vec<bool> = (0..n).map(|i| !ordered.contains(&i)).collect();
    loop {
        let sinks: Vec<usize> = (0..n).filter(|&i| left[i] && !edges.iter().any(|e| e.from == i && left[e.to])).collect();
        if sinks.is_empty() {
            break;
        }
        for i in sinks {
            left[i] = false;
        }
    }
    (0..n).filter(|&i| left[i]).collect()
}

/// Kahn's algorithm, lowest index first so the order is stable.
pub fn topological_order(n: usize, edges: &[Edge]) -> Vec<usize> {
    let mut indegree = vec![0usize; n];
    for e in edges {
        indegree[e.to] += 1;
    }
    let mut ready: std::collections::BTreeSet<usize> = (0..n).filter(|&i| indegree[i] == 0).collect();
    let mut order = Vec::with_capacity(n);
    while let Some(i) = ready.pop_first() {
        order.push(i);
        for e in edges.iter().filter(|e| e.from == i) {
            indegree[e.to] -= 1;
            if indegree[e.to] == 0 {
                ready.insert(e.to);
            }
        }
    }
    order
}

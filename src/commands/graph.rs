use std::path::Path;
use std::process::ExitCode;

use eventpro_graph::run::{load, plan};

/// Prints the first trial's graph as Mermaid or DOT: nodes with their ops, edges with ports and types.
pub fn graph(path: &Path, format: &str) -> anyhow::Result<ExitCode> {
    let registry = eventpro_operators::registry();
    let experiment = load(path, &[], registry).map_err(super::InvalidGraph)?;
    let Some(trial) = experiment.trials.first() else { return Ok(ExitCode::SUCCESS) };
    let plan = plan(&experiment.composed, trial, registry).map_err(super::InvalidGraph)?;
    let dot = format == "dot";
    println!("{}", if dot { format!("digraph \"{}\" {{\n  rankdir=LR;", plan.spec.name) } else { "flowchart LR".into() });
    for n in &plan.nodes {
        if dot {
            println!("  \"{}\" [shape=box, label=\"{}\\n{}\"];", n.id, n.id, n.op.name);
        } else {
            println!("  {}[\"{}<br/><small>{}</small>\"]", n.id.replace('-', "_"), n.id, n.op.name);
        }
    }
    for e in &plan.edges {
        let (from, to) = (&plan.nodes[e.from], &plan.nodes[e.to]);
        let out = from.op.outputs[e.from_port];
        let label = format!("{} → {} ({})", out.name, to.op.inputs[e.to_port].name, out.ty);
        if dot {
            println!("  \"{}\" -> \"{}\" [label=\"{label}\"];", from.id, to.id);
        } else {
            println!("  {} -->|\"{label}\"| {}", from.id.replace('-', "_"), to.id.replace('-', "_"));
        }
    }
    if dot {
        println!("}}");
    }
    Ok(ExitCode::SUCCESS)
}

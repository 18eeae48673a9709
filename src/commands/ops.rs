use std::path::Path;
use std::process::ExitCode;

use serde_json::Value;

fn param_lines(schema: &Value) -> Vec<String> {
    // A newtype's params (`sim.propeller`, `sim.flight`) are a reference to the wrapped struct.
    let schema = match schema["$ref"].as_str().and_then(|r| r.strip_prefix("#/$defs/")) {
        Some(name) => &schema["$defs"][name],
        None => schema,
    };
    let required: Vec<&str> = schema["required"].as_array().map(|a| a.iter().filter_map(Value::as_str).collect()).unwrap_or_default();
    let Some(props) = schema["properties"].as_object() else { return Vec::new() };
    props
        .iter()
        .map(|(name, p)| {
            let ty = match &p["type"] {
                Value::String(s) => s.clone(),
                Value::Array(a) => a.iter().filter_map(Value::as_str).collect::<Vec<_>>().join("|"),
                _ => p.get("$ref").and_then(Value::as_str).map_or("value".into(), |r| r.rsplit('/').next().unwrap_or("").to_string()),
            };
            let default = if required.contains(&name.as_str()) {
                "required".to_string()
            } else {
                p.get("default").map_or("optional".into(), |d| format!("default {d}"))
            };
            let doc = p["description"].as_str().unwrap_or("").replace('\n', " ");
            format!("    {name}: {ty}{} ({default}) — {doc}", declared_range(p))
        })
        .collect()
}

/// ` in LO..=HI` from the schema's bounds (an array's or list's on its items; an optional
/// value's on its value), or nothing.
fn declared_range(p: &Value) -> String {
    let bounds = |v: &Value| match (v.get("minimum"), v.get("maximum")) {
        (Some(lo), Some(hi)) => Some(format!(" in {lo}..={hi}")),
        (Some(lo), None) if lo != 0 => Some(format!(" ≥ {lo}")),
        _ => None,
    };
    bounds(p).or_else(|| p.get("items").and_then(bounds).map(|b| format!(", each{b}"))).unwrap_or_default()
}

pub fn ops(only: Option<&str>, json: bool) -> anyhow::Result<ExitCode> {
    let registry = eventpro_operators::registry();
    if let Some(name) = only
        && registry.get(name).is_none()
    {
        anyhow::bail!("unknown op `{name}` — known ops: {}", registry.names().join(", "));
    }
    let selected: Vec<_> = registry.ops.iter().filter(|o| only.is_none_or(|n| n == o.name)).collect();
    if json {
        let v: Vec<Value> = selected
            .iter()
            .map(|o| {
                serde_json::json!({
                    "name": o.name, "role": o.role, "doc": o.doc,
                    "inputs": o.inputs.iter().map(|p| serde_json::json!({"name": p.name, "type": p.ty, "doc": p.doc})).collect::<Vec<_>>(),
                    "outputs": o.outputs.iter().map(|p| serde_json::json!({"name": p.name, "type": p.ty, "doc": p.doc})).collect::<Vec<_>>(),
                    "params": (o.params_schema)(),
                })
            })
            .collect();
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(ExitCode::SUCCESS);
    }
    for o in selected {
        println!("{} ({:?})", o.name, o.role);
        println!("  {}", o.doc);
        for p in o.inputs {
            println!("  input  {}: {} — {}", p.name, p.ty, p.doc);
        }
        for p in o.outputs {
            println!("  output {}: {} — {}", p.name, p.ty, p.doc);
        }
        let params = param_lines(&(o.params_schema)());
        if !params.is_empty() {
            println!("  params:");
            for l in params {
                println!("{l}");
            }
        }
        println!();
    }
    Ok(ExitCode::SUCCESS)
}

pub fn schema(out: Option<&Path>) -> anyhow::Result<ExitCode> {
    let text = serde_json::to_string_pretty(&eventpro_graph::schema::graph_schema(eventpro_operators::registry()))? + "\n";
    match out {
        Some(p) => std::fs::write(p, text)?,
        None => print!("{text}"),
    }
    Ok(ExitCode::SUCCESS)
}

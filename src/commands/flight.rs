use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use eventpro_flight::{FlightParams, GpsPreset, MissionKind};
use eventpro_graph::run::{load, plan, run_trial};
use eventpro_graph::runtime::Progress;
use polars::prelude::DataFrame;

pub struct FlightArgs<'a> {
    pub script: Option<&'a Path>,
    pub airframe: Option<&'a str>,
    pub mission: Option<&'a str>,
    pub duration: Option<f64>,
    pub wind: Option<f64>,
    pub gps: Option<&'a str>,
    pub measured_distance: Option<f64>,
    pub from_ulog: Option<&'a Path>,
    pub seed: u64,
    pub out: &'a Path,
}

fn quoted(p: &Path) -> String {
    format!("\"{}\"", p.display().to_string().replace('\\', "\\\\").replace('"', "\\\""))
}

/// The flight's params: the script (sim.flight params) with the flags on top.
fn params(a: &FlightArgs) -> anyhow::Result<FlightParams> {
    let mut p: FlightParams = match a.script {
        Some(path) => super::read_params_file(path)?,
        None => FlightParams::default(),
    };
    if let Some(name) = a.airframe {
        p.airframe = super::airframe_named(name)?;
    }
    if let Some(m) = a.mission {
        p.mission = match m {
            "motions" => MissionKind::Motions,
            "vertical" => MissionKind::Vertical,
            "spiral" => MissionKind::Spiral,
            other => anyhow::bail!("--mission `{other}`: expected motions, vertical or spiral"),
        };
    }
    if let Some(g) = a.gps {
        p.gps = match g {
            "consumer" => GpsPreset::Consumer,
            "rtk" => GpsPreset::Rtk,
            "consumer_white" => GpsPreset::ConsumerWhite,
            other => anyhow::bail!("--gps `{other}`: expected consumer, rtk or consumer_white"),
        };
    }
    p.duration_s = a.duration.or(p.duration_s);
    if let Some(w) = a.wind {
        p.wind.speed_mps = w;
    }
    // Checked here too so bad flags fail before a run directory is made.
    if let Err(problems) = p.clone().check() {
        let lines: Vec<String> = problems.iter().map(|x| format!("  `{}`: {}", x.field, x.message)).collect();
        anyhow::bail!("invalid flight parameters:\n{}", lines.join("\n"));
    }
    Ok(p)
}

/// Simulates a flight (or reads a PX4 log) through a built-in graph into tables and an `.rrd`.
pub fn flight(a: &FlightArgs) -> anyhow::Result<ExitCode> {
    std::fs::create_dir_all(a.out).with_context(|| format!("cannot create {}", a.out.display()))?;
    let graph = a.out.join("flight.yaml");
    let (source, airframe) = match a.from_ulog {
        Some(log) => {
            let log = log.canonicalize().with_context(|| format!("cannot read {}", log.display()))?;
            (format!("  - {{ id: flight, op: source.ulog, params: {{ path: {} }} }}\n", quoted(&log)), None)
        }
        None => {
            let p = params(a)?;
            let json = serde_json::to_string(&p)?;
            (format!("  - {{ id: flight, op: sim.flight, params: {json} }}\n"), Some(p.airframe.airframe()))
        }
    };
    let measured = match a.measured_distance {
        Some(d) => format!(
            "  - {{ id: measured, op: speed.measured, params: {{ distance_m: {d} }}, inputs: {{ speeds: flight.rotor_speeds }} }}\n\
             \x20 - {{ id: measured_table, op: sink.table, params: {{ name: measured_speeds }}, inputs: {{ rows: measured.estimates }} }}\n"
        ),
        None => String::new(),
    };
    let motions = "  - { id: motions, op: sink.table, params: { name: motions }, inputs: { rows: flight.motions } }\n";
    let text = format!(
        "# Written by `eventpro flight`.\nname: flight\nseed: {seed}\npace: max\nnodes:\n{source}{measured}{motions}\
         \x20 - {{ id: rotor_table, op: sink.table, params: {{ name: rotor_speeds }}, inputs: {{ rows: flight.rotor_speeds }} }}\n\
         \x20 - {{ id: truth_table, op: sink.table, params: {{ name: flight_truth }}, inputs: {{ rows: flight.truth }} }}\n\
         \x20 - {{ id: gps_table, op: sink.table, params: {{ name: gps }}, inputs: {{ rows: flight.gps }} }}\n\
         \x20 - {{ id: viz, op: sink.rerun_flight, inputs: {{ truth: flight.truth, gps: flight.gps, rotor_speeds: flight.rotor_speeds{viz_measured} }} }}\n",
        seed = a.seed,
        viz_measured = if a.measured_distance.is_some() { ", estimates: measured.estimates" } else { "" },
    );
    std::fs::write(&graph, text)?;
    if let Some(af) = &airframe {
        let hover = eventpro_flight::rpm(af.hover_omega(af.mass_kg, af.k_f));
        println!("{}: {} rotors, {:.3} kg, nominal hover {hover:.0} RPM; propeller order:", af.kind.name(), af.rotor_count(), af.mass_kg);
        for (k, r) in af.rotors.iter().enumerate() {
            let spin = if r.yaw_sign > 0.0 { "CW" } else { "CCW" };
            println!("  {k}: {} ({spin} seen from above) at ({:+.3}, {:+.3}) m", r.label, r.position.x, r.position.y);
        }
    }
    let registry = eventpro_operators::registry();
    let e = load(&graph, &[], registry).map_err(super::InvalidGraph)?;
    let trial = &e.trials[0];
    let p = plan(&e.composed, trial, registry).map_err(super::InvalidGraph)?;
    let run = run_trial(&e.composed, trial, p, a.out, &super::build_info(), &Progress::default())?;
    super::report_problems(&run.outcome);
    if run.outcome.complete() {
        summarise(&run.dir.join("tables"), a.from_ulog.is_none())?;
    }
    println!("{}", run.dir.display());
    Ok(if run.outcome.complete() { ExitCode::SUCCESS } else { ExitCode::FAILURE })
}

fn column<'a>(df: &'a DataFrame, name: &str) -> anyhow::Result<&'a polars::prelude::Series> {
    Ok(df.column(name)?.as_materialized_series())
}

/// Rotor speed ranges per motion and speed class (simulated flights) or overall (logs).
fn summarise(tables: &Path, labelled: bool) -> anyhow::Result<()> {
    let read = |name: &str| eventpro_graph::table::read_parquet(&tables.join(format!("{name}.parquet")));
    let rotors = read("rotor_speeds")?;
    let truth = read("flight_truth")?;
    let t_motion: BTreeMap<i64, (String, u32)> = {
        let t = column(&truth, "t_us")?.i64()?;
        let m = column(&truth, "motion")?.str()?;
        let s = column(&truth, "segment")?.u32()?;
        (0..truth.height()).filter_map(|i| Some((t.get(i)?, (m.get(i)?.to_string(), s.get(i)?)))).collect()
    };
    let classes: BTreeMap<u32, String> = if labelled {
        let m = read("motions")?;
        let s = column(&m, "segment")?.u32()?;
        let c = column(&m, "speed_class")?.str()?;
        (0..m.height()).filter_map(|i| Some((s.get(i)?, c.get(i)?.to_string()))).collect()
    } else {
        BTreeMap::new()
    };
    let (t, rpm) = (column(&rotors, "t_us")?.i64()?, column(&rotors, "rpm")?.f64()?);
    let commands = column(&rotors, "method")?.str()?.get(0) == Some("motor_command");
    let mut ranges: BTreeMap<(String, String), (f64, f64, f64, usize)> = BTreeMap::new();
    for i in 0..rotors.height() {
        let (Some(t), Some(r)) = (t.get(i), rpm.get(i)) else { continue };
        let (motion, class) = match t_motion.range(..=t).next_back().map(|(_, v)| v) {
            Some((m, s)) => (if m.is_empty() { "all".to_string() } else { m.clone() }, classes.get(s).cloned().unwrap_or_default()),
            None => ("all".to_string(), String::new()),
        };
        let e = ranges.entry((motion, class)).or_insert((f64::INFINITY, f64::NEG_INFINITY, 0.0, 0));
        *e = (e.0.min(r), e.1.max(r), e.2 + r, e.3 + 1);
    }
    let (what, digits) = if commands { ("normalised motor commands (no RPM in this log)", 3) } else { ("rotor speeds, RPM", 0) };
    println!("{what} by motion (min / mean / max over all rotors):");
    for ((motion, class), (lo, hi, sum, n)) in &ranges {
        println!("  {motion:<8} {class:<9} {lo:>8.digits$} / {:>8.digits$} / {hi:>8.digits$}   ({n} samples)", sum / *n as f64);
    }
    Ok(())
}

/// Where `eventpro flight` puts its run by default.
pub fn default_out(from_ulog: Option<&Path>) -> PathBuf {
    match from_ulog.and_then(|p| p.file_stem()).and_then(|s| s.to_str()) {
        Some(stem) => Path::new("runs").join(format!("flight-{stem}")),
        None => Path::new("runs").join("flight"),
    }
}

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use eventpro_events::{EventPacket, Evt3Writer};
use eventpro_graph::TruthMsg;
use eventpro_graph::yaml::{Yaml, YamlKind, from_yaml};
use eventpro_sim::{SceneKind, SimParams, Simulator};

/// Flags that override the scene file.
pub struct SimOverrides {
    pub scene: Option<String>,
    pub rpm: Option<f64>,
    pub blades: Option<u32>,
    pub duration: Option<f64>,
    pub seed: u64,
}

/// Simulates a scene into an EVT 3.0 recording plus `<stem>.truth.parquet` and `.csv`.
pub fn sim(scene_file: Option<&Path>, o: &SimOverrides, out: &Path) -> anyhow::Result<ExitCode> {
    let mut params: SimParams = match scene_file {
        Some(path) => super::read_params_file(path)?,
        None => from_yaml(&Yaml::new(YamlKind::Map(Vec::new()), eventpro_graph::yaml::Span::unknown()))
            .map_err(|e| anyhow::anyhow!("{}", e.message))?,
    };
    if let Some(s) = &o.scene {
        params.scene = match s.as_str() {
            "indoor_testbed" => SceneKind::IndoorTestbed,
            "drone" => SceneKind::Drone,
            other => anyhow::bail!("--scene `{other}`: expected indoor_testbed or drone"),
        };
    }
    if let Some(r) = o.rpm {
        params.rpm = r;
    }
    if let Some(b) = o.blades {
        params.blades = b;
    }
    if let Some(d) = o.duration {
        params.duration_s = d;
    }
    let base = scene_file.and_then(Path::parent).map_or_else(|| PathBuf::from("."), Path::to_path_buf);
    let resolved = params.resolved(|p| if p.is_absolute() { p.to_path_buf() } else { base.join(p) }).map_err(|problems| {
        anyhow::anyhow!(
            "invalid simulation parameters:\n{}",
            problems.iter().map(|p| format!("  `{}`: {}", p.field, p.message)).collect::<Vec<_>>().join("\n")
        )
    })?;
    let mut sim = Simulator::new(resolved, o.seed).map_err(|e| anyhow::anyhow!("{e}"))?;
    let mut writer = Evt3Writer::create(out, sim.sensor()).with_context(|| format!("cannot create {}", out.display()))?;
    let mut events = EventPacket::default();
    let mut truth = Vec::new();
    let mut n = 0u64;
    let start = std::time::Instant::now();
    while sim.step(&mut events, &mut truth) {
        n += events.len() as u64;
        writer.write(&events)?;
        events.clear();
    }
    writer.finish()?;
    let wall = start.elapsed().as_secs_f64();
    let table = TruthMsg { samples: truth, t_us: 0 }.to_table();
    let stem = out.file_stem().and_then(|s| s.to_str()).unwrap_or("rec");
    let dir = out.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let written = table.write(dir, &format!("{stem}.truth"), true, true)?;
    println!(
        "wrote {n} events ({:.2} M events/s of sensor time, generated at {:.1} M events/s) to {}",
        n as f64 / params.duration_s / 1e6,
        n as f64 / wall / 1e6,
        out.display()
    );
    for w in written {
        println!("wrote {}", w.display());
    }
    Ok(ExitCode::SUCCESS)
}

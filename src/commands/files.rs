use std::path::Path;
use std::process::ExitCode;

use eventpro_events::{CsvWriter, EventPacket, Evt3Writer, Format, SensorSize, open_with};

fn parse_format(f: Option<&str>) -> anyhow::Result<Option<Format>> {
    f.map(|s| s.parse::<Format>().map_err(anyhow::Error::msg)).transpose()
}

pub fn inspect(file: &Path, format: Option<&str>) -> anyhow::Result<ExitCode> {
    let mut reader = open_with(file, parse_format(format)?)?;
    let info = reader.info().clone();
    let mut packet = EventPacket::default();
    let (mut n, mut on) = (0u64, 0u64);
    let (mut t_first, mut t_last) = (None, None);
    let (mut x_max, mut y_max) = (0u16, 0u16);
    loop {
        packet.clear();
        if reader.read_into(&mut packet, 1 << 16)? == 0 {
            break;
        }
        n += packet.len() as u64;
        on += packet.on_count() as u64;
        t_first = t_first.or(packet.first_t());
        t_last = packet.last_t();
        x_max = x_max.max(packet.x.iter().copied().max().unwrap_or(0));
        y_max = y_max.max(packet.y.iter().copied().max().unwrap_or(0));
    }
    println!("file:      {}", file.display());
    println!("format:    {} ({})", info.format, info.format.description());
    match info.sensor {
        Some(s) => println!("sensor:    {s} (from the header)"),
        None => println!("sensor:    not in the header; events span {}x{}", x_max as u32 + 1, y_max as u32 + 1),
    }
    println!("events:    {n} ({on} ON, {} OFF)", n - on);
    if let (Some(a), Some(b)) = (t_first, t_last) {
        let dur = (b - a) as f64 * 1e-6;
        println!("time:      {a} us to {b} us ({dur:.6} s)");
        if dur > 0.0 {
            println!("rate:      {:.3} M events/s", n as f64 / dur / 1e6);
        }
    }
    for (k, v) in &info.header {
        println!("header:    {k} {v}");
    }
    Ok(ExitCode::SUCCESS)
}

pub fn convert(input: &Path, output: &Path, format: Option<&str>, sensor: Option<&str>) -> anyhow::Result<ExitCode> {
    let mut reader = open_with(input, parse_format(format)?)?;
    let sensor = match sensor {
        Some(s) => {
            let (w, h) = s.split_once('x').ok_or_else(|| anyhow::anyhow!("--sensor `{s}`: expected WxH, e.g. 1280x720"))?;
            Some(SensorSize { width: w.parse()?, height: h.parse()? })
        }
        None => reader.info().sensor,
    };
    let ext = output.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
    let n = match ext.as_str() {
        "raw" | "evt3" => {
            let sensor =
                sensor.ok_or_else(|| anyhow::anyhow!("{} has no sensor size in its header: pass --sensor WxH", input.display()))?;
            let mut w = Evt3Writer::create(output, sensor)?;
            let n = copy_events(reader.as_mut(), |p| w.write(p))?;
            w.finish()?;
            n
        }
        "csv" | "txt" => {
            let mut w = CsvWriter::create(output)?;
            let n = copy_events(reader.as_mut(), |p| w.write(p))?;
            w.finish()?;
            n
        }
        other => anyhow::bail!("{}: unknown output extension `{other}`: use .raw (EVT 3.0) or .csv", output.display()),
    };
    println!("wrote {n} events to {}", output.display());
    Ok(ExitCode::SUCCESS)
}

/// Streams every event of `reader` into `write`; returns the count.
fn copy_events(
    reader: &mut dyn eventpro_events::EventReader,
    mut write: impl FnMut(&EventPacket) -> std::io::Result<()>,
) -> anyhow::Result<u64> {
    let mut packet = EventPacket::default();
    let mut n = 0u64;
    loop {
        packet.clear();
        if reader.read_into(&mut packet, 1 << 16)? == 0 {
            return Ok(n);
        }
        n += packet.len() as u64;
        write(&packet)?;
    }
}

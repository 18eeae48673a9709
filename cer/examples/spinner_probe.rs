//! Diagnostic probe (not a pipeline feature): CMax maximised jointly over the rotation centre
//! (a 2 px grid within 16 px of CX, CY) and the speed (600-2000 RPM in 10 RPM steps) on one
//! time window of a recording, every event within RADIUS px of CX, CY (every STRIDE-th one).
//! On the Prophesee spinner (`0 50000 130`, stride 1, ~5 min) it finds the axis (313, 203)
//! and 1160 RPM (19.33 rev/s; the EEPPR dataset says 19.6, a fit of the dot's angle 19.4):
//! the objective itself is right for an off-centre dot given a long enough window. Usage:
//! cargo run --release -p eventpro-cer --example spinner_probe -- FILE CX CY T0_US T1_US [RADIUS] [STRIDE]
use eventpro_cer::{Batch, CmaxParams, WarpImage, objective};
use eventpro_events::EventPacket;

fn main() {
    let a: Vec<String> = std::env::args().collect();
    if a.len() < 6 {
        eprintln!("usage: spinner_probe FILE CX CY T0_US T1_US [RADIUS] [STRIDE]");
        std::process::exit(2);
    }
    let (cx, cy): (f64, f64) = (a[2].parse().unwrap_or(0.0), a[3].parse().unwrap_or(0.0));
    let (t0, t1): (i64, i64) = (a[4].parse().unwrap_or(0), a[5].parse().unwrap_or(0));
    let radius: f64 = a.get(6).and_then(|s| s.parse().ok()).unwrap_or(120.0);
    let stride: usize = a.get(7).and_then(|s| s.parse().ok()).unwrap_or(1).max(1);
    let mut r = eventpro_events::open(std::path::Path::new(&a[1])).expect("open");
    let mut p = EventPacket::default();
    while r.read_into(&mut p, 1 << 16).expect("read") > 0 {}
    let t_ref = (t0 + t1) / 2;
    let (mut x, mut y, mut t) = (Vec::new(), Vec::new(), Vec::new());
    let first = p.t.first().copied().unwrap_or(0);
    for i in (0..p.len()).step_by(stride) {
        let ti = p.t[i] - first;
        let (dx, dy) = (p.x[i] as f64 - cx, p.y[i] as f64 - cy);
        if ti >= t0 && ti < t1 && dx * dx + dy * dy <= radius * radius {
            x.push(p.x[i] as f32);
            y.push(p.y[i] as f32);
            t.push(((ti - t_ref) as f64 * 1e-6) as f32);
        }
    }
    println!("{} events in the window and disc", x.len());
    let params = CmaxParams::default();
    let mut img = WarpImage::default();
    // Joint search: centre on a 2 px grid within 16 px, speed 600-2000 RPM in 10 RPM steps.
    let mut best = (0.0, 0.0, 0.0, f64::MIN);
    for i in -8..=8 {
        for j in -8..=8 {
            let (ccx, ccy) = (cx + 2.0 * i as f64, cy + 2.0 * j as f64);
            let batch = Batch { x: &x, y: &y, t_s: &t, cx: ccx, cy: ccy, radius };
            for k in 60..=200 {
                let rpm = k as f64 * 10.0;
                let v = objective(&batch, rpm * std::f64::consts::TAU / 60.0, &params, &mut img);
                if v > best.3 {
                    best = (ccx, ccy, rpm, v);
                }
            }
        }
    }
    println!("best centre ({:.0}, {:.0}) at {:.0} RPM ({:.2} rev/s)", best.0, best.1, best.2, best.2 / 60.0);
}

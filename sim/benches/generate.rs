//! Simulator throughput on one core: `cargo bench -p eventpro-sim --bench generate`.
//! Prints, per scene at 3000 RPM, the event rate of the scene (events per second of sensor
//! time) and the generation speed (events per second of wall time).

use std::time::Instant;

use eventpro_events::EventPacket;
use eventpro_sim::{SceneKind, SimParams, Simulator};

fn main() {
    println!("| scene | events | scene rate (M ev/s of sensor time) | generated (M ev/s, one core, best of 3) |");
    println!("|---|---:|---:|---:|");
    type Case = (&'static str, fn(&mut SimParams));
    let cases: [Case; 4] = [
        ("indoor_testbed 3000 RPM", |p| p.scene = SceneKind::IndoorTestbed),
        ("drone 6x, 20 m, 3000 RPM", |p| p.scene = SceneKind::Drone),
        ("drone 6x, 10 m, 3000 RPM", |p| {
            p.scene = SceneKind::Drone;
            p.distance_m = Some(10.0);
        }),
        ("indoor 0.2 m, 6000 RPM (dense)", |p| {
            p.distance_m = Some(0.2);
            p.rpm = 6000.0;
        }),
    ];
    // `cargo bench -p eventpro-sim --bench generate -- drone` runs the matching cases only.
    let filter: Vec<String> = std::env::args().skip(1).filter(|a| !a.starts_with("--")).collect();
    for (name, f) in cases {
        if !filter.is_empty() && !filter.iter().any(|x| name.contains(x.as_str())) {
            continue;
        }
        let mut p = SimParams::defaults().expect("defaults");
        p.duration_s = 1.0;
        f(&mut p);
        // Best of three: this machine's speed varies between runs.
        let mut best = f64::INFINITY;
        let mut n = 0usize;
        for _ in 0..3 {
            let r = p.resolved(|x| x.to_path_buf()).expect("valid");
            let start = Instant::now();
            let mut sim = Simulator::new(r, 1).expect("simulator");
            let mut ev = EventPacket::default();
            let mut truth = Vec::new();
            n = 0;
            while sim.step(&mut ev, &mut truth) {
                n += ev.len();
                ev.clear();
            }
            best = best.min(start.elapsed().as_secs_f64());
        }
        println!("| {name} | {n} | {:.2} | {:.1} |", n as f64 / p.duration_s / 1e6, n as f64 / best / 1e6);
    }
}

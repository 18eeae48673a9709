//! Latency of the segmentation kernel on one core: `cargo bench -p eventpro-cer --bench
//! segment`. The simulated scenes of `just realtime`, their events thinned evenly to 8 M
//! events/s (what `filter.heatmap`'s rate cap hands `segment.kmeans` in `eventpro
//! estimate`), cut into 2 ms windows and segmented in turn, five times over; prints the
//! median time per window and per event, and a checksum of the segments (events and the
//! discs' centres) that a change meant to keep the output must keep.

use std::time::Instant;

use eventpro_cer::segmenter::{Segmenter, SegmenterParams};
use eventpro_events::EventPacket;
use eventpro_sim::{SceneKind, SimParams, Simulator};

const WINDOW_US: i64 = 2000;
const RATE_EVENTS_PER_S: f64 = 8e6;

fn params() -> SegmenterParams {
    // `segment.kmeans`'s defaults.
    SegmenterParams {
        window_us: WINDOW_US,
        max_iter: 20,
        centre_smoothing: 0.8,
        radius_quantile: 0.98,
        centre_refine_iters: 3,
        fit_ellipse: true,
        shape_memory_us: 100_000,
        min_tilt_deg: 10.0,
        shape_noise_px: 4.0,
        max_rim_change: 0.015,
        shape_agreement_windows: 3,
        shape_refit_windows: 4,
    }
}

fn main() {
    println!("| scene | propellers | windows | events per window | median per window (us) | ns per event | checksum |");
    println!("|---|---:|---:|---:|---:|---:|---|");
    for (name, scene, distance_m, propellers) in [
        ("indoor rotor, 1 m", SceneKind::IndoorTestbed, None, 1u32),
        ("quadrotor, 5 m", SceneKind::Drone, Some(5.0), 4),
        ("hexacopter, 10 m", SceneKind::Drone, Some(10.0), 6),
    ] {
        let mut p = SimParams::defaults().expect("defaults");
        p.scene = scene;
        p.duration_s = 0.2;
        p.distance_m = distance_m;
        p.rpm = if scene == SceneKind::Drone { 4000.0 } else { 6000.0 };
        if scene == SceneKind::Drone {
            p.propellers = Some(propellers);
        }
        let mut sim = Simulator::new(p.resolved(|x| x.to_path_buf()).expect("valid"), 1).expect("simulator");
        let sensor = sim.sensor();
        let (mut ev, mut truth) = (EventPacket::default(), Vec::new());
        while sim.step(&mut ev, &mut truth) {}
        let stride = ((ev.len() as f64 / 0.2 / RATE_EVENTS_PER_S).round() as usize).max(1);
        let thinned: Vec<u32> = (0..ev.len()).step_by(stride).map(|i| i as u32).collect();
        let ev = ev.gather(&thinned);
        let t0 = ev.first_t().unwrap_or(0).div_euclid(WINDOW_US) * WINDOW_US;
        let mut windows = Vec::new();
        let mut at = 0;
        while at < ev.len() {
            let start = t0 + windows.len() as i64 * WINDOW_US;
            let end = at + ev.t[at..].partition_point(|&t| t < start + WINDOW_US);
            let mut w = EventPacket::with_capacity(end - at);
            w.extend_from_range(&ev, at..end);
            windows.push((start, w));
            at = end;
        }
        let mut per_round = Vec::new();
        let mut checksum = 0u64;
        for _ in 0..5 {
            let mut seg = Segmenter::new(params(), propellers as usize);
            let started = Instant::now();
            let mut sum = 0u64;
            for (start, w) in &windows {
                for s in seg.segment(w, sensor, *start, false) {
                    sum = sum.wrapping_mul(31).wrapping_add(s.events.len() as u64 ^ s.disc.cx.to_bits() ^ s.disc.radius.to_bits());
                }
            }
            per_round.push(started.elapsed().as_secs_f64());
            checksum = sum;
        }
        per_round.sort_by(f64::total_cmp);
        let median = per_round[per_round.len() / 2];
        println!(
            "| {name} | {propellers} | {} | {:.0} | {:.0} | {:.1} | {checksum:016x} |",
            windows.len(),
            ev.len() as f64 / windows.len() as f64,
            1e6 * median / windows.len() as f64,
            1e9 * median / ev.len() as f64
        );
    }
}

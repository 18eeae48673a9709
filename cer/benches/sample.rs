//! Latency of density importance sampling on one core: `cargo bench -p eventpro-cer --bench
//! sample`. The simulated scenes of `just realtime`, thinned evenly to 8 M events/s (as
//! `filter.heatmap`'s rate cap hands them on in `eventpro estimate`), segmented in 2 ms
//! windows, each propeller's events cut into 4 ms batches (`batch.adaptive`'s usual length
//! on these scenes) and sampled down to 1,500 events at the batcher's default neighbourhood
//! (2 px, 200 µs), five times over; prints the median time per batch and per event, and a
//! checksum of the kept indices that a change meant to keep the output must keep.

use std::time::Instant;

use eventpro_cer::sample::density_sample;
use eventpro_cer::segmenter::{Segmenter, SegmenterParams};
use eventpro_events::EventPacket;
use eventpro_sim::{SceneKind, SimParams, Simulator};

const WINDOW_US: i64 = 2000;
const BATCH_US: i64 = 4000;
const RATE_EVENTS_PER_S: f64 = 8e6;
const KEPT: usize = 1500;

fn segmenter_params() -> SegmenterParams {
    SegmenterParams {
        window_us: WINDOW_US,
        max_iter: 20,
        centre_smoothing: 0.8,
        radius_quantile: 0.98,
        centre_refine_iters: 3,
        fit_ellipse: false,
        shape_memory_us: 100_000,
        min_tilt_deg: 10.0,
        shape_noise_px: 4.0,
        max_rim_change: 0.015,
        shape_agreement_windows: 3,
        shape_refit_windows: 4,
    }
}

/// Each propeller's events of `ev`, cut into batches of [`BATCH_US`].
fn batches(ev: &EventPacket, propellers: usize, sensor: eventpro_events::SensorSize) -> Vec<EventPacket> {
    let mut seg = Segmenter::new(segmenter_params(), propellers);
    let mut open: Vec<EventPacket> = vec![EventPacket::default(); propellers];
    let mut out = Vec::new();
    let t0 = ev.first_t().unwrap_or(0).div_euclid(WINDOW_US) * WINDOW_US;
    let (mut at, mut start) = (0, t0);
    while at < ev.len() {
        let end = at + ev.t[at..].partition_point(|&t| t < start + WINDOW_US);
        let mut w = EventPacket::with_capacity(end - at);
        w.extend_from_range(ev, at..end);
        for s in seg.segment(&w, sensor, start, false) {
            let batch = &mut open[s.propeller as usize % propellers];
            batch.extend_from_range(&s.events, 0..s.events.len());
        }
        start += WINDOW_US;
        if (start - t0) % BATCH_US == 0 {
            out.extend(open.iter_mut().map(std::mem::take).filter(|b| b.len() > KEPT));
        }
        at = end;
    }
    out
}

fn main() {
    println!("| scene | batches | events per batch | median per batch (us) | ns per event | checksum |");
    println!("|---|---:|---:|---:|---:|---|");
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
        let batches = batches(&ev.gather(&thinned), propellers as usize, sensor);
        let events: usize = batches.iter().map(EventPacket::len).sum();
        let mut per_round = Vec::new();
        let mut checksum = 0u64;
        for _ in 0..5 {
            let started = Instant::now();
            let mut sum = 0u64;
            for (i, b) in batches.iter().enumerate() {
                for k in density_sample(&b.x, &b.y, &b.t, 2.0, 200, KEPT, i as u64) {
                    sum = sum.wrapping_mul(31).wrapping_add(k as u64);
                }
            }
            per_round.push(started.elapsed().as_secs_f64());
            checksum = sum;
        }
        per_round.sort_by(f64::total_cmp);
        let median = per_round[per_round.len() / 2];
        println!(
            "| {name} | {} | {:.0} | {:.1} | {:.1} | {checksum:016x} |",
            batches.len(),
            events as f64 / batches.len().max(1) as f64,
            1e6 * median / batches.len().max(1) as f64,
            1e9 * median / events.max(1) as f64
        );
    }
}

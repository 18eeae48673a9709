//! Latency of density importance sampling on one core: `cargo bench -p eventpro-cer --bench
//! sample`. The simulated scenes of `just realtime`, thinned evenly to 8 M events/s (as
//! `filter.heatmap`'s rate cap hands them on in `eventpro estimate`), segmented in 2 ms
//! windows, each propeller's events cut into 4 ms batches (`batch.adaptive`'s usual length
//! on these scenes) and sampled down to 1,500 events at the batcher's default neighbourhood
//! (2 px, 200 µs), five times over; prints the median time per batch and per event, and a
//! checksum of the kept indices that a change meant to keep the output must keep.

mod common;

use eventpro_cer::sample::density_sample;
use eventpro_cer::segmenter::Segmenter;
use eventpro_events::EventPacket;

const BATCH_US: i64 = 4000;
const KEPT: usize = 1500;

/// Each propeller's events of `scene`, cut into batches of [`BATCH_US`] (those of more than
/// [`KEPT`] events).
fn batches(scene: &common::Scene) -> Vec<EventPacket> {
    let k = scene.propellers as usize;
    let mut seg = Segmenter::new(common::segmenter_params(), k);
    let mut open: Vec<EventPacket> = vec![EventPacket::default(); k];
    let mut out = Vec::new();
    let t0 = scene.windows.first().map_or(0, |(start, _)| *start);
    for (start, w) in &scene.windows {
        for s in seg.segment(w, scene.sensor, *start, false) {
            open[s.propeller as usize % k].extend_from_range(&s.events, 0..s.events.len());
        }
        if (start + common::WINDOW_US - t0) % BATCH_US == 0 {
            out.extend(open.iter_mut().map(std::mem::take).filter(|b| b.len() > KEPT));
        }
    }
    out
}

fn main() {
    println!("| scene | batches | events per batch | median per batch (us) | ns per event | checksum |");
    println!("|---|---:|---:|---:|---:|---|");
    for scene in common::scenes() {
        let batches = batches(&scene);
        let events: usize = batches.iter().map(EventPacket::len).sum();
        let (median, checksum) = common::timed(5, || {
            let mut sum = 0u64;
            for (i, b) in batches.iter().enumerate() {
                for k in density_sample(&b.x, &b.y, &b.t, 2.0, 200, KEPT, i as u64) {
                    sum = sum.wrapping_mul(31).wrapping_add(k as u64);
                }
            }
            sum
        });
        let n = batches.len().max(1);
        println!(
            "| {} | {} | {:.0} | {:.1} | {:.1} | {checksum:016x} |",
            scene.name,
            batches.len(),
            events as f64 / n as f64,
            1e6 * median / n as f64,
            1e9 * median / events.max(1) as f64
        );
    }
}

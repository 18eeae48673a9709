//! Latency of the segmentation kernel on one core: `cargo bench -p eventpro-cer --bench
//! segment`. The simulated scenes of `just realtime`, their events thinned evenly to 8 M
//! events/s (what `filter.heatmap`'s rate cap hands `segment.kmeans` in `eventpro
//! estimate`), cut into 2 ms windows and segmented in turn, five times over; prints the
//! median time per window and per event, and a checksum of the segments (events and the
//! discs' centres) that a change meant to keep the output must keep.

mod common;

use eventpro_cer::segmenter::Segmenter;

fn main() {
    println!("| scene | propellers | windows | events per window | median per window (us) | ns per event | checksum |");
    println!("|---|---:|---:|---:|---:|---:|---|");
    for scene in common::scenes() {
        let (median, checksum) = common::timed(5, || {
            let mut seg = Segmenter::new(common::segmenter_params(), scene.propellers as usize);
            let mut sum = 0u64;
            for (start, w) in &scene.windows {
                for s in seg.segment(w, scene.sensor, *start, false) {
                    sum = sum.wrapping_mul(31).wrapping_add(s.events.len() as u64 ^ s.disc.cx.to_bits() ^ s.disc.radius.to_bits());
                }
            }
            sum
        });
        let (windows, events) = (scene.windows.len(), scene.windows.iter().map(|(_, w)| w.len()).sum::<usize>());
        println!(
            "| {} | {} | {windows} | {:.0} | {:.0} | {:.1} | {checksum:016x} |",
            scene.name,
            scene.propellers,
            events as f64 / windows as f64,
            1e6 * median / windows as f64,
            1e9 * median / events as f64
        );
    }
}

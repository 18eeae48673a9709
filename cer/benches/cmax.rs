//! Latency of one CMax estimate on one core: `cargo bench -p eventpro-cer --bench cmax`.
//! Simulated indoor testbed and drone rotor batches; cold (global scan) and tracked (with the
//! previous estimate as prior), with nearest voting (the kernel's default) and bilinear
//! voting (`speed.cmax`'s default). Prints a table of median and worst latency per estimate.

use std::time::Instant;

use eventpro_cer::{Batch, CmaxParams, Voting, WarpImage, estimate};
use eventpro_events::EventPacket;
use eventpro_sim::{SceneKind, SimParams, Simulator};

fn main() {
    println!("| scene | batch | events | voting | mode | median latency (us) | max of 40 (us) | evaluations | RPM (truth 3000) |");
    println!("|---|---|---:|---|---|---:|---:|---:|---:|");
    // Batch lengths and sizes as the CER graphs use them: experiments/cer/indoor.yaml (4 ms,
    // 1500 sampled events), drone.yaml (a half turn at 3000 RPM, 1500 sampled events);
    // `sample 0` votes every event of the batch.
    for (scene, len_us, sample) in [
        (SceneKind::IndoorTestbed, 2000i64, 0usize),
        (SceneKind::IndoorTestbed, 4000, 1500),
        (SceneKind::Drone, 4000, 0),
        (SceneKind::Drone, 10_000, 1500),
    ] {
        let mut p = SimParams::defaults().expect("defaults");
        p.scene = scene;
        p.duration_s = 0.45;
        let mut sim = Simulator::new(p.resolved(|x| x.to_path_buf()).expect("valid"), 1).expect("simulator");
        let (mut ev, mut truth) = (EventPacket::default(), Vec::new());
        while sim.step(&mut ev, &mut truth) {}
        let t = truth.iter().find(|t| t.propeller == 0).cloned().expect("truth");
        let batches: Vec<(Vec<f32>, Vec<f32>, Vec<f32>)> = (0..40)
            .map(|k| {
                let t0 = 10_000 + k * len_us;
                let mid = t0 as f64 + len_us as f64 / 2.0;
                let (mut x, mut y, mut ts) = (Vec::new(), Vec::new(), Vec::new());
                for i in 0..ev.len() {
                    let (ex, ey) = (ev.x[i] as f64, ev.y[i] as f64);
                    if ev.t[i] >= t0 && ev.t[i] < t0 + len_us && (ex - t.cx).hypot(ey - t.cy) <= t.radius_px {
                        x.push(ex as f32);
                        y.push(ey as f32);
                        ts.push(((ev.t[i] as f64 - mid) * 1e-6) as f32);
                    }
                }
                if sample == 0 {
                    return (x, y, ts);
                }
                let t_us: Vec<i64> = ts.iter().map(|&t| (t as f64 * 1e6) as i64).collect();
                let keep = eventpro_cer::sample::density_sample(&x, &y, &t_us, 2.0, 200, sample, k as u64);
                (keep.iter().map(|&i| x[i]).collect(), keep.iter().map(|&i| y[i]).collect(), keep.iter().map(|&i| ts[i]).collect())
            })
            .collect();
        for voting in [Voting::Nearest, Voting::Bilinear] {
            let p = CmaxParams { voting, ..CmaxParams::default() };
            let mut prior = None;
            for mode in ["cold", "tracked"] {
                let mut times = Vec::new();
                let (mut evals, mut rpm, mut n) = (0, 0.0, 0);
                for (x, y, ts) in &batches {
                    let b = Batch { x, y, t_s: ts, cx: t.cx, cy: t.cy, radius: t.radius_px };
                    let mut img = WarpImage::default();
                    let start = Instant::now();
                    let e = estimate(&b, &p, if mode == "tracked" { prior } else { None }, &mut img).expect("estimate");
                    times.push(start.elapsed().as_secs_f64() * 1e6);
                    prior = Some(e.omega);
                    (evals, rpm, n) = (e.evaluations, e.rpm, x.len());
                }
                times.sort_by(f64::total_cmp);
                let worst = times[times.len() - 1];
                println!(
                    "| {scene:?} | {} ms | {n} | {voting:?} | {mode} | {:.0} | {worst:.0} | {evals} | {rpm:.2} |",
                    len_us / 1000,
                    times[times.len() / 2]
                );
            }
        }
    }
}

//! The paper's baselines on simulated rotors, one core: `cargo bench -p eventpro-cer --bench
//! baselines`. EEPPR: time per estimate (0.5 s read) with the sparse correlation, and the
//! dense 3-D correlation of the same windows for comparison (identical values, checked).
//! Ev-Tach: RMAE and time per slice for several slice lengths.

use std::time::Instant;

use eventpro_cer::eeppr::{self, EepprParams, Roi, VoxelGrid};
use eventpro_cer::evtach::{IcpParams, KdTree, icp, unalias};
use eventpro_events::EventPacket;
use eventpro_sim::{SceneKind, SimParams, Simulator};

/// A slice's points and weights.
type Cloud = (Vec<[f64; 2]>, Vec<f64>);

fn simulate(rpm: f64, seconds: f64) -> (EventPacket, f64, f64, f64) {
    let mut p = SimParams::defaults().expect("defaults");
    p.scene = SceneKind::IndoorTestbed;
    p.rpm = rpm;
    p.duration_s = seconds;
    let mut sim = Simulator::new(p.resolved(|x| x.to_path_buf()).expect("valid"), 1).expect("simulator");
    let (mut ev, mut truth) = (EventPacket::default(), Vec::new());
    while sim.step(&mut ev, &mut truth) {}
    let t = truth.first().cloned().expect("truth");
    (ev, t.cx, t.cy, t.radius_px)
}

fn main() {
    println!(
        "| EEPPR, indoor | RPM | ROI (px) | estimate, sparse (ms) | RPM estimated | one window: dense (ms) | sparse (ms) | speed-up |"
    );
    println!("|---|---:|---:|---:|---:|---:|---:|---:|");
    for rpm in [1500.0, 3000.0, 9000.0] {
        let (ev, cx, cy, r) = simulate(rpm, 0.55);
        let roi = Roi { x0: (cx - r) as u16, y0: (cy - r) as u16, x1: (cx + r) as u16, y1: (cy + r) as u16 };
        let p = EepprParams::default();
        let start = Instant::now();
        let result = eeppr::estimate(&ev, roi, 500_000, &p);
        let sparse_ms = start.elapsed().as_secs_f64() * 1e3;
        let est = result.frequency_hz.map_or(f64::NAN, |f| 60.0 * f / 2.0);
        // One 45x45 window in the blade area, at the depth the method used.
        let grid = VoxelGrid::new(&ev, roi, 500_000, result.aggreg_t_us);
        let pixels: Vec<usize> = (0..45).flat_map(|y| (0..45).map(move |x| y * grid.width + x)).collect();
        let depth = 20;
        let t0 = Instant::now();
        let d = eeppr::dense_correlation(&grid, &pixels, depth);
        let dense_ms = t0.elapsed().as_secs_f64() * 1e3;
        let t1 = Instant::now();
        let s = eeppr::correlate(&grid, &pixels, depth);
        let one_sparse_ms = t1.elapsed().as_secs_f64() * 1e3;
        assert!(d == s, "dense and sparse correlations differ");
        println!(
            "| | {rpm:.0} | {}x{} | {sparse_ms:.1} | {est:.1} | {dense_ms:.1} | {one_sparse_ms:.3} | {:.0}x |",
            grid.width,
            grid.height,
            dense_ms / one_sparse_ms.max(1e-6)
        );
    }
    println!();
    println!("| Ev-Tach, indoor | RPM | slice (us) | time weighted | slices | RMAE (%) | per slice (us) |");
    println!("|---|---:|---:|---|---:|---:|---:|");
    for rpm in [1500.0, 3000.0, 9000.0] {
        let (ev, cx, cy, _) = simulate(rpm, 0.2);
        for slice_us in [250i64, 500, 1000] {
            for weighted in [false, true] {
                let mut prev: Option<Cloud> = None;
                let mut omega = 0.0;
                let (mut errors, mut times) = (Vec::new(), Vec::new());
                let mut i = 0;
                let mut t_start = 10_000i64;
                while t_start + slice_us < 200_000 {
                    let (mut pts, mut w) = (Vec::new(), Vec::new());
                    while i < ev.len() && ev.t[i] < t_start + slice_us {
                        if ev.t[i] >= t_start && i % 4 == 0 {
                            pts.push([ev.x[i] as f64 - cx, ev.y[i] as f64 - cy]);
                            w.push(if weighted { (ev.t[i] - t_start) as f64 / slice_us as f64 + 1e-3 } else { 1.0 });
                        }
                        i += 1;
                    }
                    let start = Instant::now();
                    if let Some((pp, pw)) = &prev {
                        let dt = slice_us as f64 * 1e-6;
                        let tree = KdTree::new(&pts);
                        if let Some(rigid) = icp(pp, pw, &tree, omega * dt, &IcpParams::default()) {
                            omega = unalias(rigid.angle, 2, omega * dt) / dt;
                            errors.push((omega.abs() * 60.0 / std::f64::consts::TAU - rpm).abs() / rpm);
                        }
                    }
                    times.push(start.elapsed().as_secs_f64() * 1e6);
                    prev = Some((pts, w));
                    t_start += slice_us;
                }
                times.sort_by(f64::total_cmp);
                let rmae = 100.0 * errors.iter().sum::<f64>() / errors.len().max(1) as f64;
                println!("| | {rpm:.0} | {slice_us} | {weighted} | {} | {rmae:.2} | {:.0} |", errors.len(), times[times.len() / 2]);
            }
        }
    }
}

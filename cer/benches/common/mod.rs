//! What the segmentation and sampling benches share: the simulated scenes of `just realtime`
//! as `segment.kmeans` sees them in `eventpro estimate` (thinned evenly to 8 M events/s, the
//! heatmap filter's rate cap), cut into its 2 ms windows, and its default settings.

use eventpro_cer::segmenter::SegmenterParams;
use eventpro_events::{EventPacket, SensorSize};
use eventpro_sim::{SceneKind, SimParams, Simulator};

pub const WINDOW_US: i64 = 2000;
const RATE_EVENTS_PER_S: f64 = 8e6;
const DURATION_S: f64 = 0.2;

/// `segment.kmeans`'s defaults.
pub fn segmenter_params() -> SegmenterParams {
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

/// A scene: its name, its propellers, the sensor, and its 2 ms windows (start, events).
pub struct Scene {
    pub name: &'static str,
    pub propellers: u32,
    pub sensor: SensorSize,
    pub windows: Vec<(i64, EventPacket)>,
}

/// The indoor rotor at 1 m, the quadrotor at 5 m and the hexacopter at 10 m, seed 1.
pub fn scenes() -> Vec<Scene> {
    [
        ("indoor rotor, 1 m", SceneKind::IndoorTestbed, None, 1u32),
        ("quadrotor, 5 m", SceneKind::Drone, Some(5.0), 4),
        ("hexacopter, 10 m", SceneKind::Drone, Some(10.0), 6),
    ]
    .into_iter()
    .map(|(name, scene, distance_m, propellers)| {
        let mut p = SimParams::defaults().expect("defaults");
        p.scene = scene;
        p.duration_s = DURATION_S;
        p.distance_m = distance_m;
        p.rpm = if scene == SceneKind::Drone { 4000.0 } else { 6000.0 };
        if scene == SceneKind::Drone {
            p.propellers = Some(propellers);
        }
        let mut sim = Simulator::new(p.resolved(|x| x.to_path_buf()).expect("valid"), 1).expect("simulator");
        let sensor = sim.sensor();
        let (mut ev, mut truth) = (EventPacket::default(), Vec::new());
        while sim.step(&mut ev, &mut truth) {}
        let stride = ((ev.len() as f64 / DURATION_S / RATE_EVENTS_PER_S).round() as usize).max(1);
        let thinned: Vec<u32> = (0..ev.len()).step_by(stride).map(|i| i as u32).collect();
        Scene { name, propellers, sensor, windows: windows(&ev.gather(&thinned)) }
    })
    .collect()
}

/// `ev` cut into windows of [`WINDOW_US`] aligned to its multiples.
fn windows(ev: &EventPacket) -> Vec<(i64, EventPacket)> {
    let t0 = ev.first_t().unwrap_or(0).div_euclid(WINDOW_US) * WINDOW_US;
    let mut windows = Vec::new();
    let mut at = 0;
    while at < ev.len() {
        let start = t0 + windows.len() as i64 * WINDOW_US;
        let end = at + ev.t[at..].partition_point(|&t| t < start + WINDOW_US);
        let mut w = EventPacket::with_capacity(end - at);
        w.extend_from_range(ev, at..end);
        windows.push((start, w));
        at = end;
    }
    windows
}

/// The median of `rounds` timings of `run` (seconds), and the checksum of the last.
pub fn timed(rounds: usize, mut run: impl FnMut() -> u64) -> (f64, u64) {
    let mut times = Vec::new();
    let mut checksum = 0;
    for _ in 0..rounds {
        let started = std::time::Instant::now();
        checksum = run();
        times.push(started.elapsed().as_secs_f64());
    }
    times.sort_by(f64::total_cmp);
    (times[times.len() / 2], checksum)
}

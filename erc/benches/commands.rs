//! Feature extraction + prediction per window, one core (target: <= 0.5 ms for the SVM):
//! a simulated delivery hexacopter's six motions at Moderate speed, true rotor speeds at
//! 200 Hz, 100 ms windows; each classifier trained on all windows, then timed per window.
//! `cargo bench -p eventpro-erc --bench commands` prints a table.

use std::time::Instant;

use eventpro_erc::{ClassifierParams, FeatureParams, ModelKind, Segment, fit, labelled_windows, window_features};
use eventpro_flight::{FlightParams, FlightSim, Motion};
use ndarray::Array2;
use realfft::RealFftPlanner;

fn main() {
    let params = FlightParams { episodes_per_motion: 4, ..FlightParams::default() };
    let (sim, out) = FlightSim::run(params.check().expect("valid"), 1).expect("flies");
    let n = sim.vehicle().rotor_count();
    let series: Vec<Vec<(i64, f64)>> =
        (0..n).map(|k| out.truth.iter().map(|r| (r.t_us, eventpro_flight::rpm(r.state.rotor[k]))).collect()).collect();
    let segments: Vec<Segment> = sim
        .plan
        .segments
        .iter()
        .map(|s| Segment {
            id: s.id,
            t_start_us: (s.t_start_s * 1e6) as i64,
            t_end_us: (s.t_end_s * 1e6) as i64,
            class: Motion::ALL.iter().position(|m| *m == s.motion).unwrap_or(0),
        })
        .collect();
    let fp = FeatureParams::default();
    let windows = labelled_windows(&segments, fp.window_us, fp.window_us);
    let mut planner = RealFftPlanner::new();
    let mut rows = Vec::new();
    let mut y = Vec::new();
    for w in &windows {
        if let Some(f) = window_features(&series, w.t_end_us, &fp, &mut planner) {
            rows.extend(f);
            y.push(w.class);
        }
    }
    let x = Array2::from_shape_vec((y.len(), 5 * n), rows).expect("shape");
    println!("| model | windows | features us (median) | features + prediction us (median) | p99 |");
    println!("|---|---|---|---|---|");
    for model in ModelKind::ALL {
        let trained = fit(&ClassifierParams { model, ..ClassifierParams::default() }, &x, &y).expect("fits");
        let (mut feat, mut total) = (Vec::new(), Vec::new());
        for w in windows.iter().take(400) {
            let start = Instant::now();
            let Some(f) = window_features(&series, w.t_end_us, &fp, &mut planner) else { continue };
            feat.push(start.elapsed().as_secs_f64() * 1e6);
            let row = Array2::from_shape_vec((1, f.len()), f).expect("row");
            std::hint::black_box(trained.predict(&row));
            total.push(start.elapsed().as_secs_f64() * 1e6);
        }
        feat.sort_by(f64::total_cmp);
        total.sort_by(f64::total_cmp);
        println!(
            "| {} | {} | {:.1} | {:.1} | {:.1} |",
            model.name(),
            y.len(),
            feat[feat.len() / 2],
            total[total.len() / 2],
            total[total.len() * 99 / 100]
        );
    }
}

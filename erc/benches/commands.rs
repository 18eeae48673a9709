//! Feature extraction + prediction per window, one core (target: <= 0.5 ms for the SVM):
//! a simulated delivery hexacopter's six motions at Moderate speed, true rotor speeds at
//! 200 Hz; each classifier trained on all windows, then timed per window. Two feature
//! settings: the paper's (five features of each rotor's squared speed, 100 ms windows) and
//! Fig. 16's `body_history` (body signals, mean + std, the change since 2 s before, 1 s
//! windows every 0.5 s: two windows' features per prediction).
//! `cargo bench -p eventpro-erc --bench commands` prints a table.

use std::time::Instant;

use eventpro_erc::{
    ClassifierParams, FeatureParams, ModelKind, RotorArm, Segment, Signals, Statistic, fit, labelled_windows, window_features,
};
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
    let layout: Vec<RotorArm> =
        sim.vehicle().airframe.rotors.iter().map(|r| RotorArm { x_m: r.position.x, y_m: r.position.y, spin: r.yaw_sign }).collect();
    let settings = [
        ("paper: rotors, 5 features, 100 ms", FeatureParams::default(), 1),
        (
            "body, mean + std, 2 s history, 1 s",
            FeatureParams {
                window_us: 1_000_000,
                signals: Signals::Body,
                layout,
                statistics: vec![Statistic::Mean, Statistic::Std],
                history_us: vec![2_000_000],
                ..FeatureParams::default()
            },
            2,
        ),
    ];
    println!("| features | model | windows | features us (median) | features + prediction us (median) | p99 |");
    println!("|---|---|---|---|---|---|");
    for (name, fp, windows_per_length) in &settings {
        bench(name, fp, fp.window_us / windows_per_length, &series, &segments, n);
    }
}

/// Times every classifier on windows every `hop_us`.
fn bench(name: &str, fp: &FeatureParams, hop_us: i64, series: &[Vec<(i64, f64)>], segments: &[Segment], n: usize) {
    let windows = labelled_windows(segments, fp.window_us, hop_us);
    let mut planner = RealFftPlanner::new();
    let mut rows = Vec::new();
    let mut y = Vec::new();
    for w in &windows {
        if let Some(f) = window_features(series, w.t_end_us, fp, &mut planner) {
            rows.extend(f);
            y.push(w.class);
        }
    }
    let x = Array2::from_shape_vec((y.len(), fp.feature_count(n)), rows).expect("shape");
    for model in ModelKind::ALL {
        let trained = fit(&ClassifierParams { model, ..ClassifierParams::default() }, &x, &y).expect("fits");
        let (mut feat, mut total) = (Vec::new(), Vec::new());
        for w in windows.iter().take(400) {
            let start = Instant::now();
            let Some(f) = window_features(series, w.t_end_us, fp, &mut planner) else { continue };
            feat.push(start.elapsed().as_secs_f64() * 1e6);
            let row = Array2::from_shape_vec((1, f.len()), f).expect("row");
            std::hint::black_box(trained.predict(&row));
            total.push(start.elapsed().as_secs_f64() * 1e6);
        }
        feat.sort_by(f64::total_cmp);
        total.sort_by(f64::total_cmp);
        println!(
            "| {name} | {} | {} | {:.1} | {:.1} | {:.1} |",
            model.name(),
            y.len(),
            feat[feat.len() / 2],
            total[total.len() / 2],
            total[total.len() * 99 / 100]
        );
    }
}

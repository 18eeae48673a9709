//! One estimator step, one core (target: prediction + EKF step <= 1 ms; the estimators use
//! the plain-array inference path, candle's is shown beside it): the default model
//! shape (history 20, horizon 10, hidden 64, 6 rotors, commands), untrained weights (the
//! cost does not depend on their values), a 100 ms step's LSTM prediction, EKF prediction
//! and one GPS update. `cargo bench -p eventpro-localize --bench step` prints a table.

use std::time::Instant;

use eventpro_localize::{ModelConfig, Normalisation, PositionFilter, StepInput, TrajectoryModel};
use nalgebra::Vector3;

fn main() {
    println!(
        "| hidden | history | horizon | candle LSTM us (median) | LSTM (plain arrays) us (median) | + EKF predict and update us (median) | p99 |"
    );
    println!("|---|---|---|---|---|---|---|");
    for (hidden, history, horizon) in [(64, 20, 10), (32, 20, 10), (128, 20, 10)] {
        let config = ModelConfig { history, horizon, hidden, layers: 1, rate_hz: 10.0, rotors: 6, use_commands: true };
        let norm = Normalisation { rpm_mean: vec![6800.0; 6], rpm_std: vec![300.0; 6], displacement_std: [0.2, 0.2, 0.1] };
        let model = TrajectoryModel::new(config, norm, 1).expect("model");
        let steps: Vec<StepInput> = (0..history)
            .map(|k| StepInput { command: Some(k % 6), rpm: vec![6800.0 + k as f64; 6], displacement: [0.1, 0.0, 0.05] })
            .collect();
        let fast = model.inference().expect("weights");
        let mut candle = Vec::new();
        for _ in 0..100 {
            let start = Instant::now();
            std::hint::black_box(model.predict(&[&steps]).expect("predicts"));
            candle.push(start.elapsed().as_secs_f64() * 1e6);
        }
        candle.sort_by(f64::total_cmp);
        let mut filter = PositionFilter::new(Vector3::zeros(), Vector3::new(1.0, 1.0, 2.0), 1.0);
        let (mut lstm, mut total) = (Vec::new(), Vec::new());
        for i in 0..300 {
            let start = Instant::now();
            let d = fast.next(&steps).expect("predicts");
            lstm.push(start.elapsed().as_secs_f64() * 1e6);
            filter.predict_displacement(Vector3::from(d), 0.1, Vector3::new(0.01, 0.01, 0.003));
            // A hover command's zero-velocity update (the extended filter's every still step).
            filter.update_zero_horizontal_velocity(eventpro_localize::HOLD_POSITION_SIGMA_MPS, eventpro_localize::HOLD_GATE);
            let predicted = filter.position();
            filter.update_position(Vector3::new(i as f64 * 0.01, 0.0, 0.0), predicted, Vector3::new(1.25, 1.25, 5.0));
            total.push(start.elapsed().as_secs_f64() * 1e6);
        }
        lstm.sort_by(f64::total_cmp);
        total.sort_by(f64::total_cmp);
        println!(
            "| {hidden} | {history} | {horizon} | {:.0} | {:.0} | {:.0} | {:.0} |",
            candle[candle.len() / 2],
            lstm[lstm.len() / 2],
            total[total.len() / 2],
            total[total.len() * 99 / 100]
        );
    }
}

use nalgebra::{Matrix2, Vector2, Vector3};
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use rand_pcg::Pcg64Mcg;

use crate::fusion::Takeoff;
use crate::fusion::{Estimate, Estimator, FlightInputs, FusionParams, GpsFix, run, tune_fusion};
use crate::kf::{GpsBias, PositionFilter};
use crate::metrics::{cdf, position_errors, summarise};
use crate::model::{ModelConfig, StepInput};
use crate::saved::SavedModel;
use crate::series::{Grid, Series, step_means, step_of};
use crate::train::{TrainParams, train};

/// The constant-velocity filter equals a per-axis textbook Kalman filter written out with
/// 2 × 2 matrices (Thrun et al., table 3.1), step for step.
#[test]
fn constant_velocity_filter_matches_the_closed_form_kalman_filter() {
    let (dt, sa, r): (f64, f64, f64) = (0.1, 0.7, 0.25);
    let mut f = PositionFilter::new(Vector3::new(1.0, 2.0, 3.0), Vector3::new(2.0, 2.0, 2.0), 1.5);
    let mut x = Vector2::new(1.0, 0.0);
    let mut p = Matrix2::new(4.0, 0.0, 0.0, 2.25);
    let a = Matrix2::new(1.0, dt, 0.0, 1.0);
    let q = Matrix2::new(dt.powi(3) / 3.0, dt * dt / 2.0, dt * dt / 2.0, dt) * sa * sa;
    let mut rng = Pcg64Mcg::seed_from_u64(3);
    let noise = Normal::new(0.0, 0.5).unwrap();
    for k in 0..50 {
        f.predict_constant_velocity(dt, sa);
        x = a * x;
        p = a * p * a.transpose() + q;
        if k % 2 == 0 {
            let z = 1.0 + 0.3 * k as f64 * dt + noise.sample(&mut rng);
            let predicted = f.position();
            f.update_position(Vector3::new(z, 2.0, 3.0), predicted, Vector3::new(r, r, r));
            let s = p[(0, 0)] + r;
            let gain = Vector2::new(p[(0, 0)] / s, p[(1, 0)] / s);
            x += gain * (z - x[0]);
            p = (Matrix2::identity() - gain * Vector2::new(1.0, 0.0).transpose()) * p;
        }
        assert!((f.x[0] - x[0]).abs() < 1e-9, "step {k}: position {} vs {}", f.x[0], x[0]);
        assert!((f.x[3] - x[1]).abs() < 1e-9, "step {k}: velocity {} vs {}", f.x[3], x[1]);
        assert!((f.p[(0, 0)] - p[(0, 0)]).abs() < 1e-9 && (f.p[(0, 3)] - p[(0, 1)]).abs() < 1e-9);
    }
}

/// With exact displacements as the process model and white GPS noise, the error falls as the
/// assumed process noise falls: the filter averages the fixes.
#[test]
fn with_perfect_predictions_error_shrinks_with_process_noise() {
    let mut rng = Pcg64Mcg::seed_from_u64(9);
    let noise = Normal::new(0.0, 1.0).unwrap();
    let truth: Vec<Vector3<f64>> = (0..600).map(|k| Vector3::new((k as f64 * 0.05).sin() * 20.0, k as f64 * 0.3, 10.0)).collect();
    let fixes: Vec<Vector3<f64>> =
        truth.iter().map(|p| p + Vector3::new(noise.sample(&mut rng), noise.sample(&mut rng), noise.sample(&mut rng))).collect();
    let error_with = |q: f64| {
        let mut f = PositionFilter::new(fixes[0], Vector3::new(1.0, 1.0, 1.0), 1.0);
        let mut total = 0.0;
        for k in 1..truth.len() {
            f.predict_displacement(truth[k] - truth[k - 1], 0.1, Vector3::new(q, q, q));
            let predicted = f.position();
            f.update_position(fixes[k], predicted, Vector3::new(1.0, 1.0, 1.0));
            if k >= 100 {
                total += (f.position() - truth[k]).norm();
            }
        }
        total / 500.0
    };
    let errors: Vec<f64> = [1.0, 1e-2, 1e-4].iter().map(|&q| error_with(q)).collect();
    assert!(errors[0] > errors[1] && errors[1] > errors[2], "{errors:?}");
    assert!(errors[2] < 0.25 * errors[0], "{errors:?}");
}

#[test]
fn step_means_average_and_hold() {
    let grid = Grid::covering(0, 400, 10_000.0); // 100 µs steps
    assert_eq!(grid.n, 4);
    let v = step_means(&[(50, 1.0), (90, 3.0), (250, 5.0)], &grid);
    assert_eq!(v, vec![2.0, 2.0, 5.0, 5.0]);
    assert_eq!(step_of(&grid, 100), Some(0));
    assert_eq!(step_of(&grid, 101), Some(1));
    assert_eq!(step_of(&grid, 0), None);
    assert_eq!(step_of(&grid, 401), None);
}

#[test]
fn position_error_is_the_mean_over_axes() {
    let estimates = [Estimate { t_us: 50, position: [3.0, -6.0, 1.0], model_displacement: [f64::NAN; 3], sigma: [0.0; 3] }];
    let reference = [(0, [0.0, 0.0, 0.0]), (100, [2.0, 2.0, 2.0])];
    let e = position_errors(&estimates, &reference);
    assert_eq!(e[0].error, [2.0, -7.0, 0.0]);
    assert!((e[0].mean_axis_m - 3.0).abs() < 1e-12);
    assert!((e[0].euclidean_m - 53f64.sqrt()).abs() < 1e-12);
    let s = summarise(&e);
    assert_eq!(s.count, 1);
    assert_eq!(cdf(&[3.0, 1.0, 2.0, f64::NAN]), vec![(1.0, 1.0 / 3.0), (2.0, 2.0 / 3.0), (3.0, 1.0)]);
}

/// A toy sequence task: flights at a piecewise-constant velocity with a speed input that
/// announces the velocity. The model must continue the motion.
fn toy_flights(seed: u64, n: usize) -> Vec<Series> {
    let mut rng = Pcg64Mcg::seed_from_u64(seed);
    let v = Normal::new(0.0, 2.0).unwrap();
    (0..n)
        .map(|_| {
            let mut s = Series::default();
            let mut p = [0.0; 3];
            let mut vel = [0.0; 3];
            for k in 0..120 {
                if k % 40 == 0 {
                    vel = [v.sample(&mut rng), v.sample(&mut rng), 0.5 * v.sample(&mut rng)];
                }
                for a in 0..3 {
                    p[a] += vel[a] * 0.1;
                }
                s.t_us.push(k * 100_000);
                s.rpm.push(vec![5000.0 + 300.0 * vel[0], 5000.0 + 300.0 * vel[1]]);
                s.command.push(Some((k / 40) as usize % 6));
                s.position.push(p);
            }
            s
        })
        .collect()
}

fn toy_config() -> ModelConfig {
    ModelConfig { history: 6, horizon: 4, hidden: 16, layers: 1, rate_hz: 10.0, rotors: 2, use_commands: true }
}

#[test]
fn lstm_learns_a_toy_sequence_and_survives_save_and_load() {
    let params =
        TrainParams { epochs: 12, batch: 32, learning_rate: 1e-2, history_noise_m: 0.0, stride: 2, seed: 5, ..TrainParams::default() };
    let mut losses = Vec::new();
    let (model, report) =
        train(toy_config(), &toy_flights(1, 24), &toy_flights(2, 6), &params, |e| losses.push(e.validation_loss)).unwrap();
    // The loss of predicting no motion, in the same standardised units.
    let std = model.normalisation.displacement_std;
    let (mut still, mut count) = (0.0, 0usize);
    for f in &toy_flights(2, 6) {
        for k in 6..f.len() - 4 {
            let mut cum = [0.0; 3];
            for s in k + 1..=k + 4 {
                for a in 0..3 {
                    cum[a] += (f.position[s][a] - f.position[s - 1][a]) / std[a];
                    still += cum[a] * cum[a];
                    count += 1;
                }
            }
        }
    }
    let still = still / count as f64;
    let best = report.epochs[report.best_epoch - 1].validation_loss;
    assert!(best < 0.1 * still, "validation losses {losses:?}, no-motion loss {still}");
    assert!(losses[0] > 1.5 * best, "{losses:?}");
    assert!(report.process_variance.iter().all(|v| v.is_finite() && *v > 0.0));

    let flight = &toy_flights(3, 1)[0];
    let steps: Vec<StepInput> = (1..=6).map(|k| flight.step_input(k)).collect();
    let before = model.predict(&[&steps]).unwrap();
    // The plain-array inference path computes the same network.
    let fast = model.inference().unwrap().predict(&steps).unwrap();
    for (a, b) in fast.iter().zip(&before[0]) {
        for k in 0..3 {
            assert!((a[k] - b[k]).abs() < 1e-5 * (1.0 + b[k].abs()), "inference {a:?} vs candle {b:?}");
        }
    }
    // The fusion tuned on validation flights: its error is what its settings give, and no
    // worse than the untuned settings' (which the grid holds).
    let mut model = model;
    let validation = toy_flights(4, 2);
    let mut rng = Pcg64Mcg::seed_from_u64(8);
    let noise = Normal::new(0.0, 0.5).unwrap();
    let fixes: Vec<Vec<GpsFix>> = validation
        .iter()
        .map(|f| {
            (0..f.len())
                .step_by(2)
                .map(|k| GpsFix {
                    t_measured_us: f.t_us[k],
                    t_delivered_us: f.t_us[k] + 100_000,
                    position: std::array::from_fn(|a| f.position[k][a] + noise.sample(&mut rng)),
                })
                .collect()
        })
        .collect();
    let flights: Vec<(FlightInputs, Vec<[f64; 3]>)> = validation
        .iter()
        .zip(&fixes)
        .map(|(f, gps)| {
            let grid = Grid { t0_us: 0, dt_us: 100_000, n: f.len() };
            (FlightInputs { grid, rpm: &f.rpm, command: &f.command, gps }, f.position.clone())
        })
        .collect();
    let base = FusionParams::new([0.25; 3]);
    let tuned = tune_fusion(&model, &flights, &base).unwrap();
    assert!(tuned.validation_error_m <= tuned.untuned_error_m, "{tuned:?}");
    let (mut sum, mut n) = (0.0, 0);
    for (flight, truth) in &flights {
        let est = run(Estimator::Fused(&model), flight, &tuned.apply(&base)).unwrap();
        let first = flight.grid.n - est.len();
        for (k, e) in est.iter().enumerate() {
            sum += (0..3).map(|a| (e.position[a] - truth[first + k][a]).abs()).sum::<f64>() / 3.0;
            n += 1;
        }
    }
    assert!((sum / n as f64 - tuned.validation_error_m).abs() < 1e-12, "{tuned:?} vs {}", sum / n as f64);
    model.fusion = Some(tuned);

    let dir = std::env::temp_dir().join(format!("eventpro-localize-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let json = dir.join("lstm.json");
    SavedModel::save(&model, &params, &report, serde_json::json!({"toy": true}), &json).unwrap();
    let (saved, loaded) = SavedModel::load(&json).unwrap();
    assert_eq!(loaded.predict(&[&steps]).unwrap(), before);
    assert_eq!(saved.process_variance, model.process_variance);
    assert_eq!(loaded.fusion, Some(tuned), "the tuned fusion survives save and load");
    std::fs::remove_dir_all(&dir).ok();

    // Same seed, same model.
    let (again, _) = train(toy_config(), &toy_flights(1, 24), &toy_flights(2, 6), &params, |_| {}).unwrap();
    assert_eq!(again.predict(&[&steps]).unwrap(), before);
}

#[test]
fn estimators_never_see_the_truth_and_fuse_better_than_gps() {
    // The estimators' inputs are speeds, commands and fixes: nothing of the truth. White GPS
    // noise around a straight climb: the constant-velocity filter must beat the raw fixes.
    let grid = Grid::covering(0, 30_000_000, 10.0);
    let truth: Vec<(i64, [f64; 3])> = grid.times().iter().map(|&t| (t, [0.0, 0.0, 2.0 * t as f64 * 1e-6])).collect();
    let mut rng = Pcg64Mcg::seed_from_u64(4);
    let n = Normal::new(0.0, 1.0).unwrap();
    let gps: Vec<GpsFix> = (0..150)
        .map(|k| {
            let t = k * 200_000 + 100_000;
            GpsFix {
                t_measured_us: t,
                t_delivered_us: t + 100_000,
                position: [n.sample(&mut rng), n.sample(&mut rng), 2.0 * t as f64 * 1e-6 + n.sample(&mut rng)],
            }
        })
        .collect();
    let rpm = vec![vec![5000.0; 2]; grid.n];
    let command = vec![None; grid.n];
    let inputs = FlightInputs { grid, rpm: &rpm, command: &command, gps: &gps };
    let params = FusionParams { sigma_accel: 0.5, ..FusionParams::new([1.0; 3]) };
    let gps_error = summarise(&position_errors(&run(Estimator::Gps, &inputs, &params).unwrap(), &truth)).mean_axis_m;
    let kf_error = summarise(&position_errors(&run(Estimator::ConstantVelocity, &inputs, &params).unwrap(), &truth)).mean_axis_m;
    assert!(kf_error < 0.6 * gps_error, "kf {kf_error} gps {gps_error}");
}

/// A Gauss-Markov GPS bias of σ 2 m (τ 30 s) under white noise of 0.5 m on a climbing,
/// circling track, fix per step; the filter is given the exact displacements.
fn biased_fixes(seed: u64) -> (Vec<Vector3<f64>>, Vec<Vector3<f64>>) {
    let mut rng = Pcg64Mcg::seed_from_u64(seed);
    let n = Normal::new(0.0, 1.0).unwrap();
    let (decay, sigma_b, white) = ((-0.1f64 / 30.0).exp(), 2.0, 0.5);
    let mut b = Vector3::new(n.sample(&mut rng), n.sample(&mut rng), n.sample(&mut rng)) * sigma_b;
    let truth: Vec<Vector3<f64>> =
        (0..600).map(|k| Vector3::new((k as f64 * 0.02).sin() * 15.0, (k as f64 * 0.02).cos() * 15.0, k as f64 * 0.05)).collect();
    let fixes = truth
        .iter()
        .map(|p| {
            let step = Vector3::new(n.sample(&mut rng), n.sample(&mut rng), n.sample(&mut rng)) * sigma_b * (1.0 - decay * decay).sqrt();
            b = b * decay + step;
            p + b + Vector3::new(n.sample(&mut rng), n.sample(&mut rng), n.sample(&mut rng)) * white
        })
        .collect();
    (truth, fixes)
}

/// With the bias modelled and the start known, an exact motion model tells the bias from the
/// motion: the error falls well below the bias. Started at the first fix instead, the same
/// filter keeps that fix's bias; without the bias model, the start alone helps little.
#[test]
fn a_known_start_and_a_bias_model_learn_the_gps_bias() {
    let bias = GpsBias { sigma_m: [2.0; 3], tau_s: 30.0 };
    let error = |anchored: bool, modelled: bool, seed: u64| {
        let (truth, fixes) = biased_fixes(seed);
        let (start, sigma) = if anchored { (truth[0], 0.1) } else { (fixes[0], (4.0f64 + 0.25).sqrt()) };
        let mut f = PositionFilter::new(start, Vector3::repeat(sigma), 0.1);
        if modelled {
            f = f.with_gps_bias(bias, !anchored);
        }
        let r = if modelled { 0.25 } else { 4.25 };
        let mut total = 0.0;
        for k in 1..truth.len() {
            f.predict_displacement(truth[k] - truth[k - 1], 0.1, Vector3::repeat(1e-6));
            let predicted = f.position();
            f.update_position(fixes[k], predicted, Vector3::repeat(r));
            total += (f.position() - truth[k]).abs().sum() / 3.0;
        }
        total / (truth.len() - 1) as f64
    };
    let mean = |anchored, modelled| (1..=8).map(|s| error(anchored, modelled, s)).sum::<f64>() / 8.0;
    let (both, start_only, bias_only, neither) = (mean(true, true), mean(true, false), mean(false, true), mean(false, false));
    assert!(both < 0.5 * neither, "anchored + bias {both:.3} m, neither {neither:.3} m");
    assert!(both < 0.6 * start_only && both < 0.6 * bias_only, "{both:.3} vs start only {start_only:.3}, bias only {bias_only:.3}");
}

/// A take-off point changes where the belief starts, not when: the anchored filter emits on
/// the same steps as the one started at the first fix (so their errors pool the same steps),
/// and its first estimate is near the pad, not near the (biased) first fix.
#[test]
fn an_anchored_estimate_starts_at_the_first_fix_on_the_pad() {
    let grid = Grid::covering(0, 5_000_000, 10.0);
    let gps: Vec<GpsFix> = (0..25)
        .map(|k| {
            let t = k * 200_000 + 300_000;
            GpsFix { t_measured_us: t, t_delivered_us: t + 120_000, position: [3.0, -2.0, 4.0] }
        })
        .collect();
    let rpm = vec![vec![5000.0; 2]; grid.n];
    let command = vec![None; grid.n];
    let inputs = FlightInputs { grid, rpm: &rpm, command: &command, gps: &gps };
    let plain = FusionParams::new([0.25, 0.25, 1.0]);
    let anchored = FusionParams {
        gps_bias: Some(GpsBias { sigma_m: [1.0, 1.0, 2.0], tau_s: 30.0 }),
        takeoff: Some(Takeoff { position: [0.0; 3], sigma_m: 0.1 }),
        ..plain.clone()
    };
    let a = run(Estimator::ConstantVelocity, &inputs, &plain).unwrap();
    let b = run(Estimator::ConstantVelocity, &inputs, &anchored).unwrap();
    assert_eq!(a.iter().map(|e| e.t_us).collect::<Vec<_>>(), b.iter().map(|e| e.t_us).collect::<Vec<_>>());
    assert!(b[0].position.iter().all(|p| p.abs() < 0.3), "first anchored estimate {:?}", b[0].position);
    assert!((a[0].position[0] - 3.0).abs() < 0.3, "first plain estimate {:?}", a[0].position);
    // A receiver that keeps saying (3, -2, 4) while the drone is still: the anchored filter
    // puts most of it into the bias, so it stays nearer the pad than the fixes.
    let last = b.last().unwrap().position;
    assert!(last[0] < 2.0 && last[2] < 3.0, "last anchored estimate {last:?}");
}

/// Known answer: from rest, 1 m/s² on z for ten 0.1 s steps moves 0.5 m at 1 m/s, and the
/// covariance grows as the constant-velocity model's (the input adds no uncertainty).
#[test]
fn an_acceleration_input_moves_the_belief_exactly() {
    let mut f = PositionFilter::new(Vector3::zeros(), Vector3::repeat(0.1), 0.1);
    let mut cv = f.clone();
    for _ in 0..10 {
        f.predict_accelerating(0.1, Vector3::new(0.0, 0.0, 1.0), Vector3::repeat(0.5));
        cv.predict_constant_velocity(0.1, 0.5);
    }
    assert!((f.position().z - 0.5).abs() < 1e-12 && (f.velocity().z - 1.0).abs() < 1e-12, "{:?}", f.x);
    assert_eq!(f.position().xy(), Vector3::<f64>::zeros().xy());
    assert!((f.p - cv.p).abs().max() < 1e-15);
}

/// Known answer: a thrust-scale belief of +0.1 on a 10 m/s² thrust adds 1 m/s² to the axis's
/// input: from rest, ten 0.1 s steps under `accel` -9 move the belief as under -8 (and as
/// under -9 without the scale modelled); the scale's uncertainty reaches the position.
#[test]
fn the_thrust_scale_state_scales_the_thrust_input() {
    use crate::kf::{AxisMotion, ThrustScale};
    let start = PositionFilter::new(Vector3::zeros(), Vector3::repeat(0.1), 0.1);
    let mut f = start.clone().with_thrust_scale(ThrustScale { sigma: 0.05, drift_per_sqrt_s: 0.0 });
    f.x[9] = 0.1;
    let mut plain = start.clone();
    let level = AxisMotion::Accelerating { accel: 0.0, sigma: 0.5, thrust: 0.0 };
    let vertical = AxisMotion::Accelerating { accel: -9.0, sigma: 0.5, thrust: 10.0 };
    for _ in 0..10 {
        f.predict(0.1, [level, level, vertical]);
        plain.predict(0.1, [level, level, vertical]);
    }
    assert!((f.velocity().z + 8.0).abs() < 1e-12 && (f.position().z + 4.0).abs() < 1e-12, "{:?}", f.x);
    assert!((plain.velocity().z + 9.0).abs() < 1e-12, "{:?}", plain.x);
    assert!((f.thrust_scale() - 0.1).abs() < 1e-15);
    // After 1 s, z moves by T t² / 2 = 5 m per unit of scale: var(z) grows by 5² · 0.05².
    let extra = f.p[(2, 2)] - plain.p[(2, 2)];
    assert!((extra - 0.0625).abs() < 1e-9, "{extra}");
}

/// Known answer: a horizontal velocity measurement of (1, 2) m/s with variance 1 on a belief
/// at rest with variance 1 moves `v_x`, `v_y` halfway and leaves the vertical axis as it was.
#[test]
fn a_horizontal_velocity_measurement_leaves_the_vertical_axis_alone() {
    let mut f = PositionFilter::new(Vector3::zeros(), Vector3::repeat(0.5), 1.0);
    let before = f.clone();
    f.update_horizontal_velocity(nalgebra::Vector2::new(1.0, 2.0), nalgebra::Vector2::new(1.0, 1.0));
    assert!((f.velocity() - Vector3::new(0.5, 1.0, 0.0)).abs().max() < 1e-12, "{:?}", f.velocity());
    assert!((f.p[(3, 3)] - 0.5).abs() < 1e-12 && (f.p[(4, 4)] - 0.5).abs() < 1e-12);
    assert_eq!((f.p[(5, 5)], f.p[(2, 2)], f.x[5]), (before.p[(5, 5)], before.p[(2, 2)], before.x[5]));
}

/// Two fixes delivered in the first step: started at the first fix, the filter takes only the
/// second as an update; started on the pad, it takes both. Each matches the filter driven by
/// hand, so no fix is dropped or counted twice.
#[test]
fn the_first_steps_fixes_are_each_used_once() {
    let grid = Grid::covering(0, 1_000_000, 10.0);
    let fix = |t: i64, x: f64| GpsFix { t_measured_us: t, t_delivered_us: t, position: [x, 0.0, 0.0] };
    let gps = vec![fix(20_000, 1.0), fix(60_000, 3.0)];
    let rpm = vec![vec![5000.0; 2]; grid.n];
    let command = vec![None; grid.n];
    let inputs = FlightInputs { grid, rpm: &rpm, command: &command, gps: &gps };
    let r = Vector3::new(0.25, 0.25, 1.0);
    let plain = FusionParams::new([r.x, r.y, r.z]);
    let anchored = FusionParams { takeoff: Some(Takeoff { position: [0.0; 3], sigma_m: 0.1 }), ..plain.clone() };
    let dt = 0.1;
    let at = |x: f64| Vector3::new(x, 0.0, 0.0);

    let mut by_hand = PositionFilter::new(at(1.0), r.map(f64::sqrt), 1.0);
    by_hand.predict_constant_velocity(dt, plain.sigma_accel);
    let now = by_hand.position();
    by_hand.update_position(at(3.0), now, r);
    let first = run(Estimator::ConstantVelocity, &inputs, &plain).unwrap()[0];
    assert!((first.position[0] - by_hand.position().x).abs() < 1e-12, "{:?} vs {:?}", first.position, by_hand.position());

    let mut by_hand = PositionFilter::new(Vector3::zeros(), Vector3::repeat(0.1), crate::fusion::TAKEOFF_SIGMA_V);
    by_hand.predict_constant_velocity(dt, plain.sigma_accel);
    for x in [1.0, 3.0] {
        let now = by_hand.position();
        by_hand.update_position(at(x), now, r);
    }
    let first = run(Estimator::ConstantVelocity, &inputs, &anchored).unwrap()[0];
    assert!((first.position[0] - by_hand.position().x).abs() < 1e-12, "{:?} vs {:?}", first.position, by_hand.position());
}

/// A vertical flight stepping `dt`: four rotors at `rpm_at(t)`, accelerating by
/// `k Σ rpm² − g` from `z0` at rest once `flying(step)`, and idling on the ground before.
fn thrust_flight(k: f64, rpm_at: impl Fn(f64) -> f64, z0: f64, steps: usize, flying: impl Fn(usize) -> bool) -> Series {
    let (dt, sub) = (0.1f64, 100);
    let mut s = Series::default();
    let (mut z, mut v) = (z0, 0.0f64);
    for i in 0..steps {
        let t0 = i as f64 * dt;
        for j in 0..sub {
            let t = t0 + (j as f64 + 0.5) * dt / sub as f64;
            let a = if flying(i) { k * 4.0 * rpm_at(t).powi(2) - crate::thrust::GRAVITY } else { 0.0 };
            z += v * dt / sub as f64 + 0.5 * a * (dt / sub as f64).powi(2);
            v += a * dt / sub as f64;
        }
        s.t_us.push(((t0 + dt) * 1e6) as i64);
        s.rpm.push(vec![if flying(i) { rpm_at(t0 + dt / 2.0) } else { 1_000.0 }; 4]);
        s.command.push(None);
        s.position.push([0.0, 0.0, z]);
    }
    s
}

/// Known answer: a flight whose vertical acceleration is exactly `1e-8 Σ rpm² − g` (speeds
/// varying smoothly) gives that law back, with a residual far below the fit's scale; the
/// ground before take-off is left out. Two flights 4 % heavier and lighter give the mean law,
/// a ±4 % spread of scales and, about their own scales, the same small residual.
#[test]
fn the_thrust_fit_recovers_the_law_that_flew_the_flight() {
    let (dt, g) = (0.1f64, crate::thrust::GRAVITY);
    let rpm_at = |t: f64| 16_000.0 + 300.0 * (0.5 * t).sin();
    let accel_at = |t: f64| 1e-8 * 4.0 * rpm_at(t).powi(2) - g;
    let fit = crate::thrust::ThrustModel::fit(&[thrust_flight(1e-8, rpm_at, 0.0, 400, |i| i >= 20)], dt, 1.0).unwrap();
    assert!((fit.coef[0] / 1e-8 - 1.0).abs() < 0.01, "{fit:?}");
    assert!((fit.coef[2] + g).abs() < 0.1, "{fit:?}");
    assert!(fit.residual_sigma_mps2 < 0.02, "{fit:?}");
    assert!((fit.accel(&[rpm_at(3.0); 4], 0.0) - accel_at(3.0)).abs() < 0.05);
    // 1.04 and 0.96 of the law, the weaker one hovering (its speeds hold it up).
    let hover = (g / (4.0 * 0.96e-8)).sqrt();
    let flights = [
        thrust_flight(1.04e-8, rpm_at, 0.0, 400, |i| i >= 20),
        thrust_flight(0.96e-8, |t| hover * (1.0 + 0.01 * (0.7 * t).sin()), 10.0, 400, |_| true),
    ];
    let fit = crate::thrust::ThrustModel::fit(&flights, dt, 1.0).unwrap();
    assert!((fit.coef[0] / 1e-8 - 1.0).abs() < 0.01, "{fit:?}");
    assert!((fit.scale_sigma - 0.04).abs() < 0.004, "{fit:?}");
    assert!(fit.residual_sigma_mps2 < 0.02, "{fit:?}");
    assert!(fit.common_scale_residual_mps2 > 0.3, "one scale for both should miss by ~0.4 m/s²: {fit:?}");
}

/// A flight whose speeds say the drone accelerates *with* its vertical speed (what a real
/// log's inflow effects fitted to) gets no drag term rather than one that would feed the
/// filter's vertical speed back into itself.
#[test]
fn the_thrust_fit_never_fits_a_drag_that_pushes() {
    let dt = 0.1f64;
    let mut s = Series::default();
    for i in 0..400 {
        let t = (i as f64 + 1.0) * dt;
        // z = 20 + 5 sin(0.5 t): v = 2.5 cos, a = -1.25 sin; the rotors give a + g - 0.3 |v| v.
        let (z, v, a) = (20.0 + 5.0 * (0.5 * t).sin(), 2.5 * (0.5 * t).cos(), -1.25 * (0.5 * t).sin());
        let w = (a + crate::thrust::GRAVITY - 0.3 * v.abs() * v) / 1e-8;
        s.t_us.push((t * 1e6) as i64);
        s.rpm.push(vec![(w / 4.0).sqrt(); 4]);
        s.command.push(None);
        s.position.push([0.0, 0.0, z]);
    }
    let fit = crate::thrust::ThrustModel::fit(&[s], dt, 1.0).unwrap();
    assert_eq!(fit.coef[1], 0.0, "{fit:?}");
}

/// A drone 5 % stronger (or lighter) than the thrust fit's mean hovers where the fit says it
/// sinks at 0.47 m/s²: with its thrust scale a state the filter learns that from the fixes
/// and follows the rotors again; without it the wrong acceleration fights every fix. With
/// the fit's own scale, modelling it costs little.
#[test]
fn the_filter_learns_a_flights_thrust_scale() {
    let error_with = |k_true: f64, thrust_scale: bool| {
        let hover = (crate::thrust::GRAVITY / (4.0 * k_true)).sqrt();
        let flight = thrust_flight(k_true, |t| hover * (1.0 + 0.01 * (0.7 * t).sin()), 10.0, 600, |_| true);
        let mut rng = Pcg64Mcg::seed_from_u64(17);
        let noise = Normal::new(0.0, 1.0).unwrap();
        let gps: Vec<GpsFix> = (0..flight.len())
            .step_by(2)
            .map(|i| {
                let z = flight.position[i][2] + noise.sample(&mut rng);
                GpsFix { t_measured_us: flight.t_us[i], t_delivered_us: flight.t_us[i], position: [0.0, 0.0, z] }
            })
            .collect();
        let grid = Grid::covering(0, 60_000_000, 10.0);
        let inputs = FlightInputs { grid, rpm: &flight.rpm, command: &flight.command, gps: &gps };
        let model = crate::thrust::ThrustModel {
            coef: [1e-8, 0.0, -crate::thrust::GRAVITY],
            residual_sigma_mps2: 0.05,
            steps: 1000,
            scale_sigma: 0.05,
            common_scale_residual_mps2: 0.3,
        };
        let params = FusionParams { thrust: Some(model), thrust_scale, ..FusionParams::new([1.0, 1.0, 1.0]) };
        let estimates = run(Estimator::ConstantVelocity, &inputs, &params).unwrap();
        let late: Vec<f64> = estimates
            .iter()
            .filter(|e| e.t_us > 30_000_000)
            .map(|e| {
                let i = flight.t_us.iter().position(|t| *t == e.t_us).unwrap();
                (e.position[2] - flight.position[i][2]).abs()
            })
            .collect();
        late.iter().sum::<f64>() / late.len() as f64
    };
    let (learned, fixed) = (error_with(1.05e-8, true), error_with(1.05e-8, false));
    assert!(learned < 0.5 * fixed, "a 5 % stronger drone: {learned:.3} m with the scale learned, {fixed:.3} m without");
    assert!(learned < 0.4, "{learned:.3} m against 0.8 m for the fixes alone");
    let (learned, fixed) = (error_with(1e-8, true), error_with(1e-8, false));
    assert!(learned < 1.3 * fixed + 0.02, "the fit's own scale: {learned:.3} m learned, {fixed:.3} m without");
}

/// On the pad, rotors idling, the thrust model says "falling at nearly g": the ground holds
/// the drone instead, so the estimate stays on the pad rather than sinking through it.
#[test]
fn idling_rotors_on_the_pad_do_not_sink_the_estimate() {
    let grid = Grid::covering(0, 5_000_000, 10.0);
    let gps: Vec<GpsFix> = (0..25)
        .map(|k| {
            let t = k * 200_000 + 100_000;
            GpsFix { t_measured_us: t, t_delivered_us: t, position: [0.0, 0.0, 0.3] }
        })
        .collect();
    let rpm = vec![vec![1_000.0; 4]; grid.n];
    let command = vec![None; grid.n];
    let inputs = FlightInputs { grid, rpm: &rpm, command: &command, gps: &gps };
    let thrust = crate::thrust::ThrustModel {
        coef: [1e-8, 0.0, -9.8],
        residual_sigma_mps2: 0.1,
        steps: 100,
        scale_sigma: 0.02,
        common_scale_residual_mps2: 0.1,
    };
    let params = FusionParams {
        thrust: Some(thrust),
        takeoff: Some(Takeoff { position: [0.0; 3], sigma_m: 0.1 }),
        gps_bias: Some(GpsBias { sigma_m: [1.0, 1.0, 2.0], tau_s: 30.0 }),
        ..FusionParams::new([0.25, 0.25, 1.0])
    };
    let lowest = run(Estimator::ConstantVelocity, &inputs, &params).unwrap().iter().map(|e| e.position[2]).fold(f64::INFINITY, f64::min);
    assert!(lowest > -0.3, "the estimate sank to {lowest} m");
    // Without the ground, the same thrust would have it fall metres in 5 s.
    assert!(thrust.accel(&rpm[0], 0.0) < -9.0);
}

/// A drone hovering at the pad while its receiver drifts 2 m east over 30 s (plus white
/// noise): told by its commands that it holds its position, the anchored filter with the bias
/// as a state puts the drift into the bias and stays near the pad; without that, a
/// constant-velocity model cannot tell the drift from motion and follows the fixes.
#[test]
fn still_commands_let_an_anchored_filter_tell_the_receivers_drift_from_motion() {
    use crate::fusion::StillCommands;
    let grid = Grid::covering(0, 30_000_000, 10.0);
    let mut rng = Pcg64Mcg::seed_from_u64(11);
    let white = Normal::new(0.0, 0.5).unwrap();
    let gps: Vec<GpsFix> = (0..150)
        .map(|k| {
            let t = k * 200_000 + 100_000;
            let drift = 2.0 * t as f64 / 30e6;
            GpsFix { t_measured_us: t, t_delivered_us: t, position: [drift + white.sample(&mut rng), white.sample(&mut rng), 0.0] }
        })
        .collect();
    let rpm = vec![vec![5000.0; 2]; grid.n];
    let hover = vec![Some(0); grid.n];
    let inputs = FlightInputs { grid, rpm: &rpm, command: &hover, gps: &gps };
    let anchored = FusionParams {
        gps_bias: Some(GpsBias { sigma_m: [1.0, 1.0, 2.0], tau_s: 30.0 }),
        takeoff: Some(Takeoff { position: [0.0; 3], sigma_m: 0.1 }),
        ..FusionParams::new([0.25, 0.25, 1.0])
    };
    let still =
        FusionParams { still: Some(StillCommands { holds_position: vec![true, false], sigma_mps: 0.05, gate: 9.0 }), ..anchored.clone() };
    let mean_abs_x = |p: &FusionParams| {
        let e = run(Estimator::ConstantVelocity, &inputs, p).unwrap();
        e.iter().map(|e| e.position[0].abs()).sum::<f64>() / e.len() as f64
    };
    let (with, without) = (mean_abs_x(&still), mean_abs_x(&anchored));
    assert!(with < 0.15, "with still commands: mean |x| {with:.3} m");
    assert!(without > 3.0 * with, "without: {without:.3} m, with: {with:.3} m");
    // A command listed as not holding (index 1) changes nothing.
    let moving = vec![Some(1); grid.n];
    let e = run(Estimator::ConstantVelocity, &FlightInputs { command: &moving, ..inputs.clone() }, &still).unwrap();
    let other = e.iter().map(|e| e.position[0].abs()).sum::<f64>() / e.len() as f64;
    assert!((other - without).abs() < 1e-12, "{other} vs {without}");
}

/// Known answer: a zero-velocity measurement of σ 1 against a belief moving at (1, 0) m/s
/// with velocity variance 1 (normalised innovation 0.5) halves `v_x`; against one sure it
/// moves at 2 m/s (variance 0.01, σ 0.05: 4 / 0.0125 = 320 > 9) it is skipped, state unchanged.
#[test]
fn a_zero_velocity_update_is_gated_by_its_normalised_innovation() {
    let mut f = PositionFilter::new(Vector3::zeros(), Vector3::repeat(0.5), 1.0);
    f.x[3] = 1.0;
    assert!(f.update_zero_horizontal_velocity(1.0, 9.0));
    assert!((f.velocity() - Vector3::new(0.5, 0.0, 0.0)).abs().max() < 1e-12, "{:?}", f.velocity());
    let mut sure = PositionFilter::new(Vector3::zeros(), Vector3::repeat(0.5), 0.1);
    sure.x[3] = 2.0;
    let before = sure.clone();
    assert!(!sure.update_zero_horizontal_velocity(0.05, 9.0));
    assert_eq!(sure, before);
    // Under a gate of 400 it is believed: gain 0.01 / 0.0125 = 0.8, so 2 m/s becomes 0.4.
    assert!(sure.update_zero_horizontal_velocity(0.05, 400.0));
    assert!((sure.velocity().x - 0.4).abs() < 1e-12, "{:?}", sure.velocity());
}

/// The floor is what the optimal filter achieves: on simulated one-axis flights whose
/// acceleration errs by exactly the floor's white noise, with a Gauss-Markov bias and white
/// fixes, the filter over `[p, v, b]` scores the floor's mean absolute error (within the
/// Monte Carlo spread); a filter that ignores the bias scores worse; and the floor grows with
/// the acceleration error.
#[test]
fn the_error_floor_is_what_the_optimal_filter_scores() {
    use crate::bound::{MotionKnowledge, ReceiverAxis, Start, error_floor};
    let knowing = |accel_sigma_mps2| MotionKnowledge { accel_sigma_mps2, thrust_scale_sigma: 0.0 };
    let receiver = ReceiverAxis { bias_sigma_m: 2.0, bias_tau_s: 30.0, white_sigma_m: 1.0, rate_hz: 5.0 };
    let (dt, duration, accel_sigma) = (0.1, 30.0, 0.2);
    let floor = error_floor(&receiver, knowing(accel_sigma), Start::PAD, dt, duration);
    let mut rng = Pcg64Mcg::seed_from_u64(21);
    let n = Normal::new(0.0, 1.0).unwrap();
    let (flights, steps) = (400, (duration / dt) as usize);
    let fix_every = (1.0 / (receiver.rate_hz * dt)).round() as usize;
    let bias = GpsBias { sigma_m: [receiver.bias_sigma_m; 3], tau_s: receiver.bias_tau_s };
    let (white, total) = (Vector3::repeat(1.0), Vector3::repeat(5.0));
    let (mut optimal, mut ignoring) = (0.0, 0.0);
    for _ in 0..flights {
        let start =
            || PositionFilter::new(Vector3::zeros(), Vector3::repeat(crate::fusion::TAKEOFF_SIGMA_M), crate::fusion::TAKEOFF_SIGMA_V);
        let (mut f, mut g) = (start().with_gps_bias(bias, false), start());
        // Truth drawn from the filters' own priors: position and velocity at the pad.
        let (mut p, mut v) = (crate::fusion::TAKEOFF_SIGMA_M * n.sample(&mut rng), crate::fusion::TAKEOFF_SIGMA_V * n.sample(&mut rng));
        let mut b = receiver.bias_sigma_m * n.sample(&mut rng);
        let decay = (-dt / receiver.bias_tau_s).exp();
        for k in 0..steps {
            // The discretised white-acceleration model the filter assumes (its Q), exactly.
            let (w1, w2) = (n.sample(&mut rng), n.sample(&mut rng));
            let (dv, dp) = (accel_sigma * dt.sqrt() * w1, accel_sigma * dt.powf(1.5) * (0.5 * w1 + w2 / 12f64.sqrt()));
            p += v * dt + dp;
            v += dv;
            b = decay * b + receiver.bias_sigma_m * (1.0 - decay * decay).sqrt() * n.sample(&mut rng);
            f.predict_constant_velocity(dt, accel_sigma);
            g.predict_constant_velocity(dt, accel_sigma);
            // A fix every receiver period, the first one period after the start.
            if (k + 1) % fix_every == 0 {
                let z = Vector3::repeat(p + b + receiver.white_sigma_m * n.sample(&mut rng));
                let (fp, gp) = (f.position(), g.position());
                f.update_position(z, fp, white);
                g.update_position(z, gp, total);
            }
            optimal += (f.position().x - p).abs();
            ignoring += (g.position().x - p).abs();
        }
    }
    let scored = optimal / (flights * steps) as f64;
    let ignored = ignoring / (flights * steps) as f64;
    assert!((scored / floor - 1.0).abs() < 0.05, "optimal filter {scored:.3} m, floor {floor:.3} m");
    assert!(ignored > 1.1 * scored, "ignoring the bias {ignored:.3} m, modelling it {scored:.3} m");
    assert!(error_floor(&receiver, knowing(0.05), Start::PAD, dt, duration) < floor);
    assert!(error_floor(&receiver, knowing(1.0), Start::PAD, dt, duration) > floor);
    // An unknown thrust scale raises it; a start at rest lowers it.
    let scaled = MotionKnowledge { thrust_scale_sigma: 0.02, ..knowing(accel_sigma) };
    assert!(error_floor(&receiver, scaled, Start::PAD, dt, duration) > floor);
    assert!(error_floor(&receiver, knowing(accel_sigma), Start::AT_REST, dt, duration) < floor);
}

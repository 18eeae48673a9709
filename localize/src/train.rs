//! Training the trajectory model: windows cut from flights, standardised with training
//! statistics, shuffled mini-batches, AdamW, backpropagation through time over the encoder
//! and the unrolled decoder; the epoch with the lowest validation loss is kept. The process
//! noise the EKF needs is the variance of the kept model's one-step displacement residual on
//! the validation flights.

use candle_core::{Device, Tensor};
use candle_nn::{AdamW, Optimizer, ParamsAdamW};
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_distr::{Distribution, Normal};
use rand_pcg::Pcg64Mcg;
use serde::{Deserialize, Serialize};

use crate::LocalizeError;
use crate::model::{ModelConfig, Normalisation, StepInput, TrajectoryModel, candle};
use crate::series::Series;

/// Training hyper-parameters.
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct TrainParams {
    pub epochs: usize,
    pub batch: usize,
    pub learning_rate: f64,
    pub weight_decay: f64,
    /// White noise added to the history's positions, m: at inference the history is the
    /// filter's estimate, not the truth, and a model that never saw a noisy history
    /// amplifies that noise.
    pub history_noise_m: f64,
    /// Use every `stride`-th window (1: all).
    pub stride: usize,
    pub seed: u64,
}

impl Default for TrainParams {
    fn default() -> Self {
        TrainParams { epochs: 30, batch: 64, learning_rate: 2e-3, weight_decay: 1e-4, history_noise_m: 0.02, stride: 1, seed: 1 }
    }
}

/// One epoch's losses (mean squared error of standardised relative positions).
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
pub struct EpochReport {
    pub epoch: usize,
    pub train_loss: f64,
    pub validation_loss: f64,
    pub seconds: f64,
}

/// What training produced besides the weights.
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
pub struct TrainReport {
    pub epochs: Vec<EpochReport>,
    pub best_epoch: usize,
    pub train_windows: usize,
    pub validation_windows: usize,
    /// Variance of the one-step displacement residual per axis on the validation flights, m².
    pub process_variance: [f64; 3],
    /// Mean Euclidean error of the predicted position at the end of the horizon on the
    /// validation flights, m.
    pub validation_horizon_error_m: f64,
}

/// Windows `(inputs, targets)` of a set of flights: inputs `[n, history, width]`, targets
/// `[n, horizon, 3]` standardised displacements.
struct Windows {
    inputs: Vec<f32>,
    targets: Vec<f32>,
    count: usize,
}

fn windows(flights: &[Series], config: &ModelConfig, norm: &Normalisation, stride: usize, noise: Option<(&mut Pcg64Mcg, f64)>) -> Windows {
    let (h, t) = (config.history, config.horizon);
    let mut w = Windows { inputs: Vec::new(), targets: Vec::new(), count: 0 };
    let mut noise = noise.filter(|n| n.1 > 0.0).and_then(|(rng, sigma)| Normal::new(0.0, sigma).ok().map(|normal| (rng, normal)));
    for f in flights {
        if f.len() < h + t + 1 {
            continue;
        }
        for k in (h..f.len() - t).step_by(stride.max(1)) {
            // History positions k−h..=k (noised): their displacements are the inputs.
            let mut positions: Vec<[f64; 3]> = f.history_positions()[k - h..=k].to_vec();
            if let Some((rng, normal)) = noise.as_mut() {
                for a in positions.iter_mut().flatten() {
                    *a += normal.sample(*rng);
                }
            }
            for (i, s) in (k + 1 - h..=k).enumerate() {
                let (p, q) = (positions[i + 1], positions[i]);
                let step =
                    StepInput { command: f.command[s], rpm: f.rpm[s].clone(), displacement: [p[0] - q[0], p[1] - q[1], p[2] - q[2]] };
                norm.features(config, &step, &mut w.inputs);
            }
            for s in k + 1..=k + t {
                let (p, q) = (f.position[s], f.position[s - 1]);
                for a in 0..3 {
                    w.targets.push(((p[a] - q[a]) / norm.displacement_std[a]) as f32);
                }
            }
            w.count += 1;
        }
    }
    w
}

/// Training statistics of `flights`.
pub fn fit_normalisation(flights: &[Series], rotors: usize) -> Result<Normalisation, LocalizeError> {
    let mut sum = vec![0.0; rotors];
    let mut sq = vec![0.0; rotors];
    let mut dsq = [0.0; 3];
    let (mut n, mut nd) = (0usize, 0usize);
    for f in flights {
        for (k, r) in f.rpm.iter().enumerate() {
            if r.len() != rotors {
                return Err(LocalizeError::Data(format!("a step has {} propeller speeds, expected {rotors}", r.len())));
            }
            for i in 0..rotors {
                sum[i] += r[i];
                sq[i] += r[i] * r[i];
            }
            n += 1;
            if k > 0 {
                for (a, d) in dsq.iter_mut().enumerate() {
                    *d += (f.position[k][a] - f.position[k - 1][a]).powi(2);
                }
                nd += 1;
            }
        }
    }
    if flights.iter().any(|f| !f.history.is_empty() && f.history.len() != f.len()) {
        return Err(LocalizeError::Data("a flight's history has a different number of steps than its positions".into()));
    }
    if n < 2 || nd < 2 {
        return Err(LocalizeError::Data("no training steps".into()));
    }
    let mean: Vec<f64> = sum.iter().map(|s| s / n as f64).collect();
    let std = sq.iter().zip(&mean).map(|(q, m)| (q / n as f64 - m * m).max(0.0).sqrt().max(1.0)).collect();
    let displacement_std = dsq.map(|d| (d / nd as f64).sqrt().max(1e-4));
    Ok(Normalisation { rpm_mean: mean, rpm_std: std, displacement_std })
}

fn tensors(w: &Windows, config: &ModelConfig, range: std::ops::Range<usize>, order: &[usize]) -> candle_core::Result<(Tensor, Tensor)> {
    let (iw, tw) = (config.history * config.input_width(), config.horizon * 3);
    let mut inputs = Vec::with_capacity(range.len() * iw);
    let mut targets = Vec::with_capacity(range.len() * tw);
    for &i in &order[range.clone()] {
        inputs.extend_from_slice(&w.inputs[i * iw..(i + 1) * iw]);
        targets.extend_from_slice(&w.targets[i * tw..(i + 1) * tw]);
    }
    let n = range.len();
    Ok((
        Tensor::from_vec(inputs, (n, config.history, config.input_width()), &Device::Cpu)?,
        Tensor::from_vec(targets, (n, config.horizon, 3), &Device::Cpu)?,
    ))
}

/// L2 loss on positions relative to the present (cumulative displacements).
fn loss(model: &TrajectoryModel, inputs: &Tensor, targets: &Tensor) -> candle_core::Result<Tensor> {
    let predicted = model.forward(inputs)?.cumsum(1)?;
    candle_nn::loss::mse(&predicted, &targets.cumsum(1)?)
}

fn mean_loss(model: &TrajectoryModel, w: &Windows, batch: usize) -> Result<f64, LocalizeError> {
    let order: Vec<usize> = (0..w.count).collect();
    let (mut total, mut n) = (0.0, 0usize);
    for start in (0..w.count).step_by(batch) {
        let end = (start + batch).min(w.count);
        let (x, y) = tensors(w, &model.config, start..end, &order).map_err(candle)?;
        total += loss(model, &x, &y).and_then(|l| l.to_scalar::<f32>()).map_err(candle)? as f64 * (end - start) as f64;
        n += end - start;
    }
    Ok(if n == 0 { f64::NAN } else { total / n as f64 })
}

/// Trains a model of `config` on `train` flights, validating on `validation` flights.
/// `progress` is called after every epoch.
pub fn train(
    config: ModelConfig,
    train: &[Series],
    validation: &[Series],
    params: &TrainParams,
    progress: impl FnMut(&EpochReport),
) -> Result<(TrajectoryModel, TrainReport), LocalizeError> {
    let norm = fit_normalisation(train, config.rotors)?;
    let model = TrajectoryModel::new(config, norm, params.seed)?;
    train_from(model, train, validation, params, progress)
}

/// Fine-tunes a trained model on other flights (e.g. part of a real log): training continues
/// from its weights. With `refit_normalisation`, the input and displacement statistics are
/// refitted on `train` first, so that another airframe's speeds (a real quad's 1,300-3,000 RPM
/// against a simulated one's 7,700) reach the network on the scale it was trained on; the
/// weights then only have to learn what differs.
pub fn fine_tune(
    mut model: TrajectoryModel,
    refit_normalisation: bool,
    train: &[Series],
    validation: &[Series],
    params: &TrainParams,
    progress: impl FnMut(&EpochReport),
) -> Result<(TrajectoryModel, TrainReport), LocalizeError> {
    if let Some(f) = train.iter().chain(validation).find(|f| f.rpm.first().is_some_and(|r| r.len() != model.config.rotors)) {
        return Err(LocalizeError::Data(format!(
            "flights with {} propellers for a model of {}",
            f.rpm.first().map_or(0, Vec::len),
            model.config.rotors
        )));
    }
    if refit_normalisation {
        model.normalisation = fit_normalisation(train, model.config.rotors)?;
    }
    train_from(model, train, validation, params, progress)
}

/// The training loop of [`train`] and [`fine_tune`], from `model`'s current weights.
fn train_from(
    mut model: TrajectoryModel,
    train: &[Series],
    validation: &[Series],
    params: &TrainParams,
    mut progress: impl FnMut(&EpochReport),
) -> Result<(TrajectoryModel, TrainReport), LocalizeError> {
    let (config, norm) = (model.config.clone(), model.normalisation.clone());
    let mut rng = Pcg64Mcg::seed_from_u64(params.seed ^ 0x5eed);
    let val = windows(validation, &config, &norm, 1, None);
    if val.count == 0 {
        return Err(LocalizeError::Data(format!("the validation flights have no window of {} + {} steps", config.history, config.horizon)));
    }
    let adam = ParamsAdamW { lr: params.learning_rate, weight_decay: params.weight_decay, ..ParamsAdamW::default() };
    let mut opt = AdamW::new(model.varmap.all_vars(), adam).map_err(candle)?;
    let mut epochs = Vec::new();
    let mut best: Option<(f64, usize, Weights)> = None;
    let mut train_windows = 0;
    for epoch in 1..=params.epochs {
        let started = std::time::Instant::now();
        // Fresh history noise every epoch.
        let w = windows(train, &config, &norm, params.stride, Some((&mut rng, params.history_noise_m)));
        if w.count == 0 {
            return Err(LocalizeError::Data(format!(
                "the training flights have no window of {} + {} steps",
                config.history, config.horizon
            )));
        }
        train_windows = w.count;
        let mut order: Vec<usize> = (0..w.count).collect();
        order.shuffle(&mut rng);
        let (mut total, mut n) = (0.0, 0usize);
        for start in (0..w.count).step_by(params.batch.max(1)) {
            let end = (start + params.batch.max(1)).min(w.count);
            let (x, y) = tensors(&w, &config, start..end, &order).map_err(candle)?;
            let l = loss(&model, &x, &y).map_err(candle)?;
            opt.backward_step(&l).map_err(candle)?;
            total += l.to_scalar::<f32>().map_err(candle)? as f64 * (end - start) as f64;
            n += end - start;
        }
        let validation_loss = mean_loss(&model, &val, 256)?;
        let report = EpochReport { epoch, train_loss: total / n as f64, validation_loss, seconds: started.elapsed().as_secs_f64() };
        progress(&report);
        epochs.push(report);
        if best.as_ref().is_none_or(|b| validation_loss < b.0) {
            best = Some((validation_loss, epoch, snapshot(&model)?));
        }
    }
    let (_, best_epoch, weights) = best.ok_or_else(|| LocalizeError::Data("no epoch was trained (epochs = 0)".into()))?;
    restore(&mut model, &weights)?;
    let (process_variance, validation_horizon_error_m) = residuals(&model, validation)?;
    model.process_variance = process_variance;
    let report =
        TrainReport { epochs, best_epoch, train_windows, validation_windows: val.count, process_variance, validation_horizon_error_m };
    Ok((model, report))
}

/// A copy of every weight, by name.
type Weights = Vec<(String, Tensor)>;

fn snapshot(model: &TrajectoryModel) -> Result<Weights, LocalizeError> {
    let data = model.varmap.data().lock().map_err(|_| LocalizeError::Model("weights lock poisoned".into()))?;
    data.iter().map(|(k, v)| Ok((k.clone(), v.as_tensor().copy().map_err(candle)?))).collect()
}

fn restore(model: &mut TrajectoryModel, weights: &[(String, Tensor)]) -> Result<(), LocalizeError> {
    for (name, t) in weights {
        model.varmap.set_one(name, t).map_err(candle)?;
    }
    Ok(())
}

/// One-step residual variance per axis and the mean end-of-horizon error on `flights`.
fn residuals(model: &TrajectoryModel, flights: &[Series]) -> Result<([f64; 3], f64), LocalizeError> {
    let (h, t) = (model.config.history, model.config.horizon);
    let mut sq = [0.0; 3];
    let (mut n, mut horizon_error) = (0usize, 0.0);
    for f in flights {
        if f.len() < h + t + 1 {
            continue;
        }
        let steps: Vec<StepInput> = (1..f.len()).map(|k| f.step_input(k)).collect();
        let ks: Vec<usize> = (h..f.len() - t).collect();
        for chunk in ks.chunks(256) {
            let histories: Vec<&[StepInput]> = chunk.iter().map(|&k| &steps[k - h..k]).collect();
            let predicted = model.predict(&histories)?;
            for (&k, p) in chunk.iter().zip(&predicted) {
                let mut end = [0.0; 3];
                for a in 0..3 {
                    sq[a] += (p[0][a] - (f.position[k + 1][a] - f.position[k][a])).powi(2);
                    end[a] = f.position[k][a] + p.iter().map(|d| d[a]).sum::<f64>() - f.position[k + t][a];
                }
                horizon_error += (end[0] * end[0] + end[1] * end[1] + end[2] * end[2]).sqrt();
                n += 1;
            }
        }
    }
    if n == 0 {
        return Err(LocalizeError::Data("no validation window".into()));
    }
    Ok((sq.map(|s| s / n as f64), horizon_error / n as f64))
}

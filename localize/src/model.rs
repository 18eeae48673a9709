//! The learning-based position prediction model (paper section 4.2): an LSTM encoder over
//! the last `history` steps and an LSTM decoder that unrolls `horizon` future steps.
//!
//! Inputs per step (our reading of the paper's three parts): the command as a one-hot vector
//! over the six basic motions (when `use_commands`), every propeller's speed, and the past
//! trajectory as the step's **displacement** `p_k − p_{k−1}` rather than an absolute
//! position: a network fed absolute coordinates learns where training flights went, one fed
//! displacements learns how drones move, which is what has to carry over to a new site.
//! Every input is standardised with statistics of the training set ([`Normalisation`]).
//!
//! The decoder starts from the encoder's final state; its input at each step is the
//! displacement it predicted the step before (zero at the first), and a linear head maps its
//! hidden state to the next standardised displacement. The L2 loss is taken on the
//! **positions** relative to the present, `Σ_{i≤j} d_i` (the cumulative sum of the predicted
//! displacements), so an error early in the horizon costs at every later step, as it would for
//! positions. Engine: candle, CPU, `f32`.

use candle_core::{DType, Device, Tensor};
use candle_nn::rnn::{LSTM, LSTMConfig, LSTMState, RNN};
use candle_nn::{Linear, Module, VarBuilder, VarMap};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64Mcg;
use serde::{Deserialize, Serialize};

use crate::LocalizeError;

/// Number of basic motions in the command one-hot (paper section 4.1).
pub const COMMANDS: usize = 6;

/// The model's shape.
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ModelConfig {
    /// Steps of history the encoder reads.
    pub history: usize,
    /// Steps the decoder predicts.
    pub horizon: usize,
    /// LSTM hidden size, encoder and decoder.
    pub hidden: usize,
    /// Stacked LSTM layers, encoder and decoder.
    pub layers: usize,
    /// Step rate, Hz: every input and output is one step of `1 / rate_hz` seconds.
    pub rate_hz: f64,
    /// Propellers, in the order of the speed inputs.
    pub rotors: usize,
    /// Whether the command one-hot is an input.
    pub use_commands: bool,
}

impl ModelConfig {
    /// Features per encoder step.
    pub fn input_width(&self) -> usize {
        if self.use_commands { COMMANDS } else { 0 }.saturating_add(self.rotors).saturating_add(3)
    }

    pub fn dt_s(&self) -> f64 {
        1.0 / self.rate_hz
    }

    /// A history the model can read: `history` steps of `rotors` speeds each.
    fn check_history(&self, history: &[StepInput]) -> Result<(), LocalizeError> {
        if history.len() != self.history {
            return Err(LocalizeError::Model(format!("history has {} steps, the model reads {}", history.len(), self.history)));
        }
        match history.iter().find(|s| s.rpm.len() != self.rotors) {
            Some(s) => {
                Err(LocalizeError::Model(format!("{} propeller speeds given, the model was trained on {}", s.rpm.len(), self.rotors)))
            }
            None => Ok(()),
        }
    }
}

/// Standardisation of inputs and outputs, fitted on the training set only.
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
pub struct Normalisation {
    /// Per propeller: mean and standard deviation of the speed, RPM.
    pub rpm_mean: Vec<f64>,
    pub rpm_std: Vec<f64>,
    /// Per axis: standard deviation of one step's displacement, m (displacements are not
    /// centred: a model should not learn a mean drift).
    pub displacement_std: [f64; 3],
}

/// One step of model input in physical units.
#[derive(Clone, Debug, PartialEq)]
pub struct StepInput {
    /// Index of the basic motion commanded (0-5), if known.
    pub command: Option<usize>,
    pub rpm: Vec<f64>,
    /// Displacement since the previous step, m.
    pub displacement: [f64; 3],
}

impl Normalisation {
    /// A standardised displacement back in metres.
    fn displacement(&self, d: &[f32]) -> [f64; 3] {
        std::array::from_fn(|a| d[a] as f64 * self.displacement_std[a])
    }

    /// The standardised feature row of one step.
    pub fn features(&self, config: &ModelConfig, step: &StepInput, out: &mut Vec<f32>) {
        if config.use_commands {
            for c in 0..COMMANDS {
                out.push(if step.command == Some(c) { 1.0 } else { 0.0 });
            }
        }
        for (k, &r) in step.rpm.iter().take(config.rotors).enumerate() {
            out.push(((r - self.rpm_mean[k]) / self.rpm_std[k]) as f32);
        }
        for a in 0..3 {
            out.push((step.displacement[a] / self.displacement_std[a]) as f32);
        }
    }
}

/// The encoder-decoder network.
pub struct TrajectoryModel {
    pub config: ModelConfig,
    pub normalisation: Normalisation,
    /// Variance of the one-step displacement error per axis, m²: the EKF's process noise.
    /// Training sets it from validation residuals; until then, one step's displacement
    /// variance (a model no better than knowing nothing).
    pub process_variance: [f64; 3],
    /// The EKF settings chosen for this model on its validation flights, if any.
    pub fusion: Option<crate::fusion::TunedFusion>,
    /// The same, tuned for a filter that models the GPS bias, starts at the take-off point and
    /// takes the thrust model's vertical acceleration.
    pub fusion_takeoff: Option<crate::fusion::TunedFusion>,
    /// The vertical acceleration from the speeds, fitted on the training flights.
    pub thrust: Option<crate::thrust::ThrustModel>,
    pub(crate) varmap: VarMap,
    encoder: Vec<LSTM>,
    decoder: Vec<LSTM>,
    head: Linear,
}

pub(crate) fn candle(e: candle_core::Error) -> LocalizeError {
    LocalizeError::Model(e.to_string())
}

impl TrajectoryModel {
    /// A new model with weights drawn from `U(−1/√hidden, 1/√hidden)` (PyTorch's LSTM
    /// initialisation) by a generator seeded with `seed`: candle's CPU device cannot be
    /// seeded, so its own initialisation is overwritten.
    pub fn new(config: ModelConfig, normalisation: Normalisation, seed: u64) -> Result<TrajectoryModel, LocalizeError> {
        let model = TrajectoryModel::build(config, normalisation)?;
        let bound = 1.0 / (model.config.hidden as f64).sqrt();
        let mut rng = Pcg64Mcg::seed_from_u64(seed);
        let data = model.varmap.data().lock().map_err(|_| LocalizeError::Model("weights lock poisoned".into()))?;
        let mut names: Vec<&String> = data.keys().collect();
        names.sort();
        for name in names {
            let var = &data[name];
            let shape = var.shape().clone();
            let values: Vec<f32> = (0..shape.elem_count()).map(|_| rng.gen_range(-bound..bound) as f32).collect();
            var.set(&Tensor::from_vec(values, shape, &Device::Cpu).map_err(candle)?).map_err(candle)?;
        }
        drop(data);
        Ok(model)
    }

    fn build(config: ModelConfig, normalisation: Normalisation) -> Result<TrajectoryModel, LocalizeError> {
        if normalisation.rpm_mean.len() != config.rotors || normalisation.rpm_std.len() != config.rotors {
            return Err(LocalizeError::Model(format!(
                "normalisation has {} propellers, the model {}",
                normalisation.rpm_mean.len(),
                config.rotors
            )));
        }
        let varmap = VarMap::new();
        let vb = VarBuilder::from_varmap(&varmap, DType::F32, &Device::Cpu);
        let stack = |prefix: &str, input: usize| -> Result<Vec<LSTM>, LocalizeError> {
            (0..config.layers)
                .map(|l| {
                    let lc = LSTMConfig { layer_idx: l, ..LSTMConfig::default() };
                    candle_nn::rnn::lstm(if l == 0 { input } else { config.hidden }, config.hidden, lc, vb.pp(prefix)).map_err(candle)
                })
                .collect()
        };
        let encoder = stack("encoder", config.input_width())?;
        let decoder = stack("decoder", 3)?;
        let head = candle_nn::linear(config.hidden, 3, vb.pp("head")).map_err(candle)?;
        let process_variance = normalisation.displacement_std.map(|s| s * s);
        Ok(TrajectoryModel {
            config,
            normalisation,
            process_variance,
            fusion: None,
            fusion_takeoff: None,
            thrust: None,
            varmap,
            encoder,
            decoder,
            head,
        })
    }

    /// Standardised displacements `[batch, horizon, 3]` from standardised inputs
    /// `[batch, history, input_width]`.
    pub(crate) fn forward(&self, inputs: &Tensor) -> candle_core::Result<Tensor> {
        let (batch, steps, _) = inputs.dims3()?;
        let mut states: Vec<LSTMState> = self.encoder.iter().map(|l| l.zero_state(batch)).collect::<candle_core::Result<_>>()?;
        for s in 0..steps {
            let mut x = inputs.narrow(1, s, 1)?.squeeze(1)?;
            for (layer, state) in self.encoder.iter().zip(states.iter_mut()) {
                *state = layer.step(&x, state)?;
                x = state.h.clone();
            }
        }
        let mut previous = Tensor::zeros((batch, 3), DType::F32, inputs.device())?;
        let mut outputs = Vec::with_capacity(self.config.horizon);
        for _ in 0..self.config.horizon {
            let mut x = previous;
            for (layer, state) in self.decoder.iter().zip(states.iter_mut()) {
                *state = layer.step(&x, state)?;
                x = state.h.clone();
            }
            previous = self.head.forward(&x)?;
            outputs.push(previous.clone());
        }
        Tensor::stack(&outputs, 1)
    }

    /// Predicted displacements of the next `horizon` steps, m, for each history in
    /// `histories` (each exactly `history` steps, oldest first).
    pub fn predict(&self, histories: &[&[StepInput]]) -> Result<Vec<Vec<[f64; 3]>>, LocalizeError> {
        let width = self.config.input_width();
        let mut flat = Vec::with_capacity(histories.len() * self.config.history * width);
        for h in histories {
            self.config.check_history(h)?;
            for step in h.iter() {
                self.normalisation.features(&self.config, step, &mut flat);
            }
        }
        let inputs = Tensor::from_vec(flat, (histories.len(), self.config.history, width), &Device::Cpu).map_err(candle)?;
        let out = self.forward(&inputs).and_then(|t| t.to_vec3::<f32>()).map_err(candle)?;
        Ok(out.into_iter().map(|steps| steps.iter().map(|d| self.normalisation.displacement(d)).collect()).collect())
    }

    /// Weights as safetensors at `path`.
    pub fn save_weights(&self, path: &std::path::Path) -> Result<(), LocalizeError> {
        self.varmap.save(path).map_err(candle)
    }

    /// A model of `config` with the weights saved at `path`.
    pub fn load(config: ModelConfig, normalisation: Normalisation, path: &std::path::Path) -> Result<TrajectoryModel, LocalizeError> {
        let mut model = TrajectoryModel::build(config, normalisation)?;
        model.varmap.load(path).map_err(|e| LocalizeError::Model(format!("{}: {e}", path.display())))?;
        Ok(model)
    }
}

/// One LSTM layer's weights, row-major as candle stores them: `w_ih` `[4H, in]`, `w_hh`
/// `[4H, H]`, gates in the order input, forget, cell, output.
struct LayerWeights {
    w_ih: Vec<f32>,
    w_hh: Vec<f32>,
    bias: Vec<f32>,
    inputs: usize,
}

/// The trained network as plain arrays for prediction one history at a time: the same
/// arithmetic as [`TrajectoryModel::forward`] without candle's per-operation dispatch, which
/// dominates at these sizes (1.6 ms against tens of µs per step; `cargo bench -p
/// eventpro-localize --bench step`).
pub struct Inference {
    config: ModelConfig,
    normalisation: Normalisation,
    encoder: Vec<LayerWeights>,
    decoder: Vec<LayerWeights>,
    head_w: Vec<f32>,
    head_b: Vec<f32>,
}

fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + (-x).exp())
}

impl LayerWeights {
    /// One step: `h`, `c` updated in place from input `x`; `gates` is scratch of 4H.
    fn step(&self, x: &[f32], h: &mut [f32], c: &mut [f32], gates: &mut [f32]) {
        let n = h.len();
        for (g, gate) in gates.iter_mut().enumerate() {
            let wi = &self.w_ih[g * self.inputs..(g + 1) * self.inputs];
            let wh = &self.w_hh[g * n..(g + 1) * n];
            let mut acc = self.bias[g];
            for (w, v) in wi.iter().zip(x) {
                acc += w * v;
            }
            for (w, v) in wh.iter().zip(h.iter()) {
                acc += w * v;
            }
            *gate = acc;
        }
        for k in 0..n {
            let (i, f, g, o) = (sigmoid(gates[k]), sigmoid(gates[n + k]), gates[2 * n + k].tanh(), sigmoid(gates[3 * n + k]));
            c[k] = f * c[k] + i * g;
            h[k] = o * c[k].tanh();
        }
    }
}

impl TrajectoryModel {
    /// The weights as plain arrays for [`Inference::predict`].
    pub fn inference(&self) -> Result<Inference, LocalizeError> {
        let data = self.varmap.data().lock().map_err(|_| LocalizeError::Model("weights lock poisoned".into()))?;
        let flat = |name: &str| -> Result<Vec<f32>, LocalizeError> {
            let t = data.get(name).ok_or_else(|| LocalizeError::Model(format!("no weight `{name}`")))?;
            t.as_tensor().flatten_all().and_then(|t| t.to_vec1::<f32>()).map_err(candle)
        };
        let layers = |prefix: &str, input: usize| -> Result<Vec<LayerWeights>, LocalizeError> {
            (0..self.config.layers)
                .map(|l| {
                    let (bi, bh) = (flat(&format!("{prefix}.bias_ih_l{l}"))?, flat(&format!("{prefix}.bias_hh_l{l}"))?);
                    Ok(LayerWeights {
                        w_ih: flat(&format!("{prefix}.weight_ih_l{l}"))?,
                        w_hh: flat(&format!("{prefix}.weight_hh_l{l}"))?,
                        bias: bi.iter().zip(&bh).map(|(a, b)| a + b).collect(),
                        inputs: if l == 0 { input } else { self.config.hidden },
                    })
                })
                .collect()
        };
        Ok(Inference {
            config: self.config.clone(),
            normalisation: self.normalisation.clone(),
            encoder: layers("encoder", self.config.input_width())?,
            decoder: layers("decoder", 3)?,
            head_w: flat("head.weight")?,
            head_b: flat("head.bias")?,
        })
    }
}

impl Inference {
    /// Predicted displacements of the next `horizon` steps, m, after `history` (exactly
    /// `history` steps, oldest first).
    pub fn predict(&self, history: &[StepInput]) -> Result<Vec<[f64; 3]>, LocalizeError> {
        self.unroll(history, self.config.horizon)
    }

    /// The next step's displacement only (what a filter step needs): the first of
    /// [`Inference::predict`], without unrolling the rest of the horizon.
    pub fn next(&self, history: &[StepInput]) -> Result<[f64; 3], LocalizeError> {
        Ok(self.unroll(history, 1)?[0])
    }

    /// The next `steps` displacements (at most the horizon the decoder was trained on).
    pub fn next_steps(&self, history: &[StepInput], steps: usize) -> Result<Vec<[f64; 3]>, LocalizeError> {
        self.unroll(history, steps.clamp(1, self.config.horizon.max(1)))
    }

    fn unroll(&self, history: &[StepInput], steps: usize) -> Result<Vec<[f64; 3]>, LocalizeError> {
        let cfg = &self.config;
        cfg.check_history(history)?;
        let n = cfg.hidden;
        let mut h = vec![vec![0f32; n]; cfg.layers];
        let mut c = vec![vec![0f32; n]; cfg.layers];
        let mut gates = vec![0f32; 4 * n];
        let mut x = Vec::with_capacity(cfg.input_width());
        let mut below = vec![0f32; n];
        for step in history {
            x.clear();
            self.normalisation.features(cfg, step, &mut x);
            for l in 0..cfg.layers {
                let input: &[f32] = if l == 0 { &x } else { &below };
                let (hl, cl) = (&mut h[l], &mut c[l]);
                self.encoder[l].step(input, hl, cl, &mut gates);
                below.copy_from_slice(hl);
            }
        }
        let mut previous = [0f32; 3];
        let mut out = Vec::with_capacity(steps);
        for _ in 0..steps {
            for l in 0..cfg.layers {
                let input: &[f32] = if l == 0 { &previous } else { &below };
                let (hl, cl) = (&mut h[l], &mut c[l]);
                self.decoder[l].step(input, hl, cl, &mut gates);
                below.copy_from_slice(hl);
            }
            for (a, p) in previous.iter_mut().enumerate() {
                *p = self.head_b[a] + self.head_w[a * n..(a + 1) * n].iter().zip(&below).map(|(w, v)| w * v).sum::<f32>();
            }
            out.push(self.normalisation.displacement(&previous));
        }
        Ok(out)
    }
}

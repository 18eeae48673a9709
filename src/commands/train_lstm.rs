//! `eventpro train-lstm`: trains the trajectory model of paper section 4.2 on simulated
//! missions (vertical and square-spiral flights at many altitudes, accelerations, winds and
//! seeds), validates on other seeds, and saves it (safetensors + JSON) for `fuse.ekf` and
//! `predict.lstm`.
//!
//! Inputs per step, as the estimators will see them: the commanded basic motion of the
//! flight plan's segment (the classifier's predictions replace it at inference), the rotor
//! speeds as `speed.measured` reports them from a camera on the pad (our measured RMAE and
//! update rate at the flight's altitude, or `--measured-distance`), sampled and held on the
//! step grid, and the true positions (noised by `history_noise_m`).

use std::path::Path;
use std::process::ExitCode;

use anyhow::Context;
use eventpro_flight::{FlightChunk, FlightParams, FlightSim, MissionKind, Motion, rpm};
use eventpro_localize::{
    FlightInputs, FusionParams, GpsFix, Grid, ModelConfig, SavedModel, Series, TrainParams, calibrate_process_variance, step_means, train,
};
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, StandardNormal};
use rand_pcg::Pcg64Mcg;

pub struct TrainArgs<'a> {
    pub script: Option<&'a Path>,
    pub flights: usize,
    pub validation: usize,
    pub altitude: (f64, f64),
    pub accel: (f64, f64),
    pub wind: (f64, f64),
    /// Fixed camera distance, m; default: each flight's cruise altitude (camera on the pad).
    pub measured_distance: Option<f64>,
    pub config: ModelConfig,
    pub train: TrainParams,
    pub seed: u64,
    /// Train on a constant-velocity GPS filter's track as the history instead of the truth.
    pub filtered_history: bool,
    /// Where the steps' commands come from (the model's input and the EKF tuning's).
    pub commands: CommandSource,
    pub out: &'a Path,
    /// Recorded in the model's JSON (`data.code_key`): `paper-figures` retrains a model made
    /// by another executable.
    pub code_key: Option<u64>,
    /// No progress bars or per-epoch lines.
    pub quiet: bool,
}

/// Where a simulated flight's per-step command comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum CommandSource {
    /// The flight plan's segment: exact, known from the segment's first instant.
    Plan,
    /// As the localization graphs infer them (`classify.commands { model: svm, window_ms: 500 }`):
    /// out-of-fold predictions of an SVM cross-validated on the flight's own windows of
    /// measured speeds, each known from its window's end, so that the model and the EKF's
    /// tuning meet the commands' lag and errors they will meet at inference. (The graphs also
    /// add the classifier's own latency, about 0.1-0.2 ms, which this leaves out.)
    Inferred,
}

/// The graphs' command inference (see [`CommandSource::Inferred`]) for a flight seeded `seed`.
fn inference_setup(seed: u64) -> anyhow::Result<eventpro_erc::CommandSetup> {
    let params: eventpro_operators::erc::commands::CommandParams =
        serde_json::from_str(r#"{ "model": "svm", "window_ms": 500 }"#).context("command inference params")?;
    let setup = params.setup().map_err(|p| anyhow::anyhow!("command inference params: {p:?}"))?;
    Ok(eventpro_erc::CommandSetup { seed, ..setup })
}

/// `(t_us known, class)` of every window the graphs' command inference predicts on a flight's
/// measured speeds, in time order.
fn inferred_commands(speeds: &[Vec<(i64, f64)>], plan: &eventpro_flight::Plan, seed: u64) -> anyhow::Result<Vec<(i64, usize)>> {
    let us = |s: f64| (s * 1e6).round() as i64;
    let segments: Vec<eventpro_erc::Segment> = plan
        .segments
        .iter()
        .map(|s| eventpro_erc::Segment {
            id: s.id,
            t_start_us: us(s.t_start_s),
            t_end_us: us(s.t_end_s),
            class: Motion::ALL.iter().position(|m| *m == s.motion).unwrap_or(0),
        })
        .collect();
    let report = eventpro_erc::cross_validate_commands(speeds, &segments, &inference_setup(seed)?)?;
    let mut known: Vec<(i64, usize)> = report.windows.iter().zip(&report.cv.predictions).map(|(w, p)| (w.t_end_us, p.1)).collect();
    known.sort_by_key(|k| k.0);
    Ok(known)
}

/// The flight settings of training flight `i`: missions alternate vertical and spiral,
/// altitude, acceleration and wind drawn uniformly from their ranges.
pub fn flight_params(base: &FlightParams, a: &TrainArgs, i: usize) -> FlightParams {
    let mut rng = Pcg64Mcg::seed_from_u64(a.seed.wrapping_mul(1_000_003).wrapping_add(i as u64));
    let mut p = base.clone();
    p.mission = if i.is_multiple_of(2) { MissionKind::Vertical } else { MissionKind::Spiral };
    let draw = |rng: &mut Pcg64Mcg, (lo, hi): (f64, f64)| if hi > lo { rng.gen_range(lo..hi) } else { lo };
    p.altitude_m = draw(&mut rng, a.altitude);
    p.accel_mps2 = draw(&mut rng, a.accel);
    p.wind.speed_mps = draw(&mut rng, a.wind);
    p.seed = Some(a.seed.wrapping_add(i as u64));
    p
}

/// A simulated flight on the model's step grid, with its GPS fixes.
pub struct Simulated {
    pub series: Series,
    pub grid: Grid,
    pub gps: Vec<GpsFix>,
    /// The receiver's error model.
    pub gps_model: eventpro_flight::GpsModel,
}

/// Simulates `params` and samples it on the model's step grid.
/// `rel_error` and `update_hz`: Count Every Rotation's measured error and rate (see
/// `speed.measured`).
pub fn simulate_series(
    params: &FlightParams,
    rate_hz: f64,
    (rel_error, update_hz): (f64, f64),
    noise_seed: u64,
    filtered_history: bool,
    commands: CommandSource,
) -> anyhow::Result<Simulated> {
    let config = params.clone().check().map_err(|p| anyhow::anyhow!("invalid flight: {p:?}"))?;
    let seed = params.seed.unwrap_or(0);
    let gps_model = config.gps;
    let (sim, chunk): (FlightSim, FlightChunk) = FlightSim::run(config, seed).map_err(|e| anyhow::anyhow!("{e}"))?;
    let rotors = sim.vehicle().rotor_count();
    let (Some(first), Some(last)) = (chunk.truth.first(), chunk.truth.last()) else { anyhow::bail!("empty flight") };
    let grid = Grid::covering(first.t_us, last.t_us, rate_hz);
    let mut rng = Pcg64Mcg::seed_from_u64(noise_seed);
    let sigma = rel_error * std::f64::consts::FRAC_PI_2.sqrt();
    // As speed.measured reports them: the truth every 1/update_hz, times 1 + σ n; then
    // sampled and held on the step grid as the estimators do.
    let period_us = (1e6 / update_hz).round().max(1.0) as i64;
    let samples: Vec<Vec<(i64, f64)>> = (0..rotors)
        .map(|k| {
            let mut samples = Vec::new();
            let mut t = first.t_us + period_us;
            while t <= last.t_us {
                let row = &chunk.truth[chunk.truth.partition_point(|r| r.t_us <= t).saturating_sub(1)];
                let n: f64 = Distribution::<f64>::sample(&StandardNormal, &mut rng);
                samples.push((t, rpm(row.state.rotor[k]) * (1.0 + sigma * n)));
                t += period_us;
            }
            samples
        })
        .collect();
    let per_rotor: Vec<Vec<f64>> = samples.iter().map(|s| step_means(s, &grid)).collect();
    let track: Vec<(i64, [f64; 3])> = chunk.truth.iter().map(|r| (r.t_us, [r.state.p.x, r.state.p.y, r.state.p.z])).collect();
    let gps: Vec<GpsFix> = chunk
        .gps
        .iter()
        .map(|f| GpsFix {
            t_measured_us: (f.t_measured_s * 1e6).round() as i64,
            t_delivered_us: (f.t_delivered_s * 1e6).round() as i64,
            position: [f.position.x, f.position.y, f.position.z],
        })
        .collect();
    let inferred = match commands {
        CommandSource::Plan => None,
        CommandSource::Inferred => Some(inferred_commands(&samples, &sim.plan, seed)?),
    };
    let command_at = |t: i64| match &inferred {
        // The latest prediction known by `t`, as `fuse.ekf` takes them.
        Some(known) => eventpro_localize::held_at(known, t),
        None => {
            let row = chunk.truth[chunk.truth.partition_point(|r| r.t_us <= t).saturating_sub(1)].segment as usize;
            let motion = sim.plan.segments[row].motion;
            Motion::ALL.iter().position(|m| *m == motion)
        }
    };
    let mut s = Series::on_grid(&grid, &per_rotor, command_at, &track);
    // With `filtered_history`, the history the model learns from is what a constant-velocity
    // filter makes of the GPS fixes (held before the first fix), the kind of estimated track
    // the EKF feeds it; otherwise the truth (plus `history_noise_m`).
    let fusion = FusionParams::new(gps_model.variance());
    if filtered_history {
        let inputs = FlightInputs { grid, rpm: &s.rpm, command: &s.command, gps: &gps };
        let estimates = eventpro_localize::run(eventpro_localize::Estimator::ConstantVelocity, &inputs, &fusion)?;
        let missing = grid.n - estimates.len();
        let first = estimates.first().map_or([0.0; 3], |e| e.position);
        s.history = std::iter::repeat_n(first, missing).chain(estimates.iter().map(|e| e.position)).collect();
    }
    Ok(Simulated { series: s, grid, gps, gps_model })
}

pub fn train_lstm(a: &TrainArgs) -> anyhow::Result<ExitCode> {
    let base: FlightParams = match a.script {
        Some(path) => super::read_params_file(path)?,
        None => FlightParams::default(),
    };
    anyhow::ensure!(a.flights >= 1 && a.validation >= 1, "--flights and --validation must be at least 1");
    std::fs::create_dir_all(a.out).with_context(|| format!("cannot create {}", a.out.display()))?;
    let hidden = |b: indicatif::ProgressBar| if a.quiet { indicatif::ProgressBar::hidden() } else { b };
    let bar = hidden(indicatif::ProgressBar::new((a.flights + a.validation) as u64))
        .with_style(indicatif::ProgressStyle::with_template("simulating flights {bar:30} {pos}/{len} {msg}")?);
    let mut all = Vec::new();
    let mut described = Vec::new();
    for i in 0..a.flights + a.validation {
        let p = flight_params(&base, a, i);
        bar.set_message(format!("{:?} {:.0} m", p.mission, p.altitude_m));
        // The camera is on the pad: the distance is the cruise altitude unless fixed.
        let distance = a.measured_distance.unwrap_or(p.altitude_m).clamp(10.0, 60.0);
        let measured = eventpro_operators::speed::measured::measured_at(distance);
        let sim = simulate_series(&p, a.config.rate_hz, measured, a.seed ^ (i as u64) << 20, a.filtered_history, a.commands)?;
        described.push(serde_json::json!({
            "mission": p.mission, "altitude_m": p.altitude_m, "accel_mps2": p.accel_mps2,
            "wind_mps": p.wind.speed_mps, "seed": p.seed, "steps": sim.series.len(),
            "measured_distance_m": distance, "speed_rel_error": measured.0, "speed_update_hz": measured.1,
            "set": if i < a.flights { "train" } else { "validation" },
        }));
        all.push(sim);
        bar.inc(1);
    }
    bar.finish_and_clear();
    let gps_model = all[a.flights].gps_model;
    let (simulated, all): (Vec<(Grid, Vec<GpsFix>)>, Vec<Series>) = all.into_iter().map(|s| ((s.grid, s.gps), s.series)).unzip();
    let rotors = all[0].rpm.first().map_or(0, Vec::len);
    let config = ModelConfig { rotors, ..a.config.clone() };
    let (train_set, validation_set) = all.split_at(a.flights);
    let steps: usize = train_set.iter().map(Series::len).sum();
    let say = |line: String| {
        if !a.quiet {
            println!("{line}");
        }
    };
    say(format!(
        "training on {} flights ({steps} steps at {} Hz), validating on {}: history {}, horizon {}, hidden {}, layers {}, {} rotors, commands {}",
        a.flights, config.rate_hz, a.validation, config.history, config.horizon, config.hidden, config.layers, rotors, config.use_commands
    ));
    let bar = hidden(indicatif::ProgressBar::new(a.train.epochs as u64))
        .with_style(indicatif::ProgressStyle::with_template("epoch {pos}/{len} {bar:30} {msg} [{elapsed_precise}]")?);
    let started = std::time::Instant::now();
    let (mut model, mut report) = train(config, train_set, validation_set, &a.train, |e| {
        let line = format!("  epoch {:>3}: loss {:.4}  validation {:.4}  {:.1} s", e.epoch, e.train_loss, e.validation_loss, e.seconds);
        // A hidden bar (not a terminal) prints nothing: say each epoch instead.
        if bar.is_hidden() {
            say(line);
        } else {
            bar.println(line);
        }
        bar.inc(1);
    })?;
    bar.finish_and_clear();
    // The vertical acceleration from the speeds, on the training flights' airborne steps.
    // Flights that never leave the ground's metre give no fit; the model is still usable
    // without `thrust`.
    match eventpro_localize::ThrustModel::fit(train_set, model.config.dt_s(), eventpro_localize::thrust::GROUND_M) {
        Ok(thrust) => {
            say(format!(
                "thrust model: a_z = {:.4e} Σrpm² {:+.4e} |v_z|v_z {:+.3} m/s², flights' scales ±{:.2} %, residual σ {:.3} m/s² \
                 (all at the mean scale {:.3}) over {} steps",
                thrust.coef[0],
                thrust.coef[1],
                thrust.coef[2],
                100.0 * thrust.scale_sigma,
                thrust.residual_sigma_mps2,
                thrust.common_scale_residual_mps2,
                thrust.steps
            ));
            model.thrust = Some(thrust);
        }
        Err(e) => eprintln!("warning: no thrust model ({e}): fuse.ekf's `thrust` will refuse this model"),
    }
    // The EKF's process noise from closed-loop residuals on the validation flights.
    let teacher_forced = report.process_variance;
    let fusion = FusionParams::new(gps_model.variance());
    let validation_inputs: Vec<(FlightInputs, Vec<[f64; 3]>)> = simulated[a.flights..]
        .iter()
        .zip(validation_set)
        .map(|((grid, gps), s)| (FlightInputs { grid: *grid, rpm: &s.rpm, command: &s.command, gps }, s.position.clone()))
        .collect();
    report.process_variance = calibrate_process_variance(&mut model, &validation_inputs, &fusion, 3)?;
    say(format!(
        "process noise (one-step σ, m): teacher-forced {:.3} / {:.3} / {:.3}, closed-loop {:.3} / {:.3} / {:.3}",
        teacher_forced[0].sqrt(),
        teacher_forced[1].sqrt(),
        teacher_forced[2].sqrt(),
        report.process_variance[0].sqrt(),
        report.process_variance[1].sqrt(),
        report.process_variance[2].sqrt()
    ));
    let tuned = eventpro_localize::tune_fusion(&model, &validation_inputs, &fusion)?;
    say(format!(
        "EKF tuned on the validation flights: process_scale {}, adaptive_window {}, model_use {:?}: error {:.3} m (untuned {:.3} m)",
        tuned.process_scale, tuned.adaptive_window, tuned.model_use, tuned.validation_error_m, tuned.untuned_error_m
    ));
    model.fusion = Some(tuned);
    // The filter that models the GPS bias and starts on the pad (the missions take off from
    // the origin), with the thrust and the commands' holds, tuned separately: it weighs the
    // model differently.
    let takeoff = FusionParams {
        takeoff: Some(eventpro_localize::Takeoff { position: [0.0; 3], sigma_m: eventpro_localize::TAKEOFF_SIGMA_M }),
        thrust: model.thrust,
        still: Some(eventpro_operators::localize::hold_position(eventpro_localize::HOLD_POSITION_SIGMA_MPS, eventpro_localize::HOLD_GATE)),
        ..eventpro_operators::localize::fusion_for(&gps_model, eventpro_operators::localize::GpsBiasUse::Model)
    };
    let tuned = eventpro_localize::tune_fusion(&model, &validation_inputs, &takeoff)?;
    say(format!(
        "EKF with GPS bias, take-off point, thrust and the commands' holds, tuned: process_scale {}, adaptive_window {}, model_use {:?}: error {:.3} m (untuned {:.3} m)",
        tuned.process_scale, tuned.adaptive_window, tuned.model_use, tuned.validation_error_m, tuned.untuned_error_m
    ));
    model.fusion_takeoff = Some(tuned);
    let seconds = started.elapsed().as_secs_f64();
    let build = super::build_info();
    let data = serde_json::json!({
        "simulator": "eventpro-flight", "base_params": base, "flights": described,
        "speeds": "speed.measured's model at measured_distance_m (per flight)", "commands": a.commands,
        "process_variance_teacher_forced": teacher_forced, "calibration_gps_variance": fusion.gps_variance,
        "training_seconds": seconds, "git_revision": build.git_revision, "version": build.version,
        "code_key": a.code_key.map(|k| format!("{k:016x}")),
    });
    let json = a.out.join("lstm.json");
    let weights = SavedModel::save(&model, &a.train, &report, data, &json)?;
    say(format!(
        "best epoch {} of {}; validation error at the horizon ({} steps) {:.2} m; {seconds:.0} s",
        report.best_epoch,
        report.epochs.len(),
        model.config.horizon,
        report.validation_horizon_error_m,
    ));
    say(format!("{}\n{}", json.display(), weights.display()));
    Ok(ExitCode::SUCCESS)
}

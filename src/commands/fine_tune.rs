//! `eventpro fine-tune-lstm`: continues training a trajectory model on the start of a real
//! flight (the tables `eventpro flight --from-ulog` writes), recalibrates its EKF settings on
//! the rest of that start, and leaves the remainder of the flight for evaluation.
//!
//! Split (ours): steps before `train_until_s` train; the last quarter of them validates (best
//! epoch, closed-loop process noise, EKF tuning). Nothing after `train_until_s` is read, so a
//! graph that scores from there (`metrics.position_error`'s `skip_s`) measures held-out data.
//! Commands are the log's own derived motion labels, as the simulator's plan is in training.

use std::path::Path;
use std::process::ExitCode;

use anyhow::Context;
use eventpro_flight::Motion;
use eventpro_graph::table::{f64_columns, read_f64_columns, read_table};
use eventpro_localize::{FlightInputs, FusionParams, GpsFix, Grid, SavedModel, Series, TrainParams, step_means};

pub struct FineTuneArgs<'a> {
    pub model: &'a Path,
    /// Folder with rotor_speeds, flight_truth, gps and motions tables.
    pub tables: &'a Path,
    pub train_until_s: f64,
    pub refit_normalisation: bool,
    pub train: TrainParams,
    pub out: &'a Path,
}

/// `<dir>/<name>.parquet`'s `columns` as f64 (`eventpro flight --from-ulog` writes them).
fn columns(dir: &Path, name: &str, columns: &[&str]) -> anyhow::Result<Vec<Vec<f64>>> {
    let path = dir.join(format!("{name}.parquet"));
    read_f64_columns(&path, columns).with_context(|| format!("{}: expected `eventpro flight --from-ulog` tables", dir.display()))
}

/// The flight on the model's step grid from `t0` to `t1` (µs), and its GPS fixes there.
struct RealFlight {
    rotor_samples: Vec<Vec<(i64, f64)>>,
    track: Vec<(i64, [f64; 3])>,
    /// (t_start_us, t_end_us, class)
    labels: Vec<(i64, i64, usize)>,
    gps: Vec<GpsFix>,
}

impl RealFlight {
    fn read(dir: &Path) -> anyhow::Result<RealFlight> {
        let c = columns(dir, "rotor_speeds", &["propeller", "t_us", "rpm"])?;
        let rotors = c[0].iter().fold(0usize, |m, &p| m.max(p as usize + 1));
        let mut rotor_samples = vec![Vec::new(); rotors];
        for i in 0..c[0].len() {
            if c[2][i].is_finite() {
                rotor_samples[c[0][i] as usize].push((c[1][i] as i64, c[2][i]));
            }
        }
        let c = columns(dir, "flight_truth", &["t_us", "x", "y", "z"])?;
        let track = (0..c[0].len()).map(|i| (c[0][i] as i64, [c[1][i], c[2][i], c[3][i]])).collect();
        let c = columns(dir, "gps", &["t_us", "x", "y", "z"])?;
        let gps = (0..c[0].len())
            .map(|i| GpsFix { t_measured_us: c[0][i] as i64, t_delivered_us: c[0][i] as i64, position: [c[1][i], c[2][i], c[3][i]] })
            .collect();
        let path = dir.join("motions.parquet");
        let df = read_table(&path).with_context(|| format!("{}: expected `eventpro flight --from-ulog` tables", dir.display()))?;
        let c = f64_columns(&df, &path, &["t_start_us", "t_end_us"])?;
        let motion = df.column("motion").with_context(|| format!("{}: no column `motion`", path.display()))?;
        let motion = motion.as_materialized_series().str()?.clone();
        let labels = (0..df.height())
            .filter_map(|i| {
                let class = Motion::parse(motion.get(i)?)? as usize;
                Some((c[0][i] as i64, c[1][i] as i64, class))
            })
            .collect();
        Ok(RealFlight { rotor_samples, track, labels, gps })
    }

    /// The stretch `t0..t1` on a grid at `rate_hz`, with the fixes delivered in it.
    fn series(&self, t0: i64, t1: i64, rate_hz: f64) -> (Series, Grid, Vec<GpsFix>) {
        let grid = Grid::covering(t0, t1, rate_hz);
        let per_rotor: Vec<Vec<f64>> = self.rotor_samples.iter().map(|s| step_means(s, &grid)).collect();
        let command_at = |t: i64| self.labels.iter().find(|l| l.0 <= t && t < l.1).map(|l| l.2);
        let s = Series::on_grid(&grid, &per_rotor, command_at, &self.track);
        let gps = self.gps.iter().filter(|f| f.t_delivered_us > t0 && f.t_delivered_us <= t1).copied().collect();
        (s, grid, gps)
    }
}

pub fn fine_tune_lstm(a: &FineTuneArgs) -> anyhow::Result<ExitCode> {
    let (base, model) = SavedModel::load(a.model)?;
    let flight = RealFlight::read(a.tables)?;
    let (Some(first), Some(last)) = (flight.track.first(), flight.track.last()) else {
        anyhow::bail!("{}: the flight_truth table is empty", a.tables.display())
    };
    let until = first.0 + (a.train_until_s * 1e6).round() as i64;
    anyhow::ensure!(
        a.train_until_s > 0.0 && until < last.0,
        "--train-until-s {}: expected more than 0 and less than the flight's {:.1} s",
        a.train_until_s,
        (last.0 - first.0) as f64 * 1e-6
    );
    let split = first.0 + (until - first.0) * 3 / 4;
    let rate = model.config.rate_hz;
    let model_dt = model.config.dt_s();
    let (train_series, _, _) = flight.series(first.0, split, rate);
    let (validation_series, grid, gps) = flight.series(split, until, rate);
    let needed = model.config.history + model.config.horizon + 1;
    anyhow::ensure!(
        train_series.len() >= needed && validation_series.len() >= needed,
        "--train-until-s {}: {} training and {} validation steps; the model needs {needed} each (history + horizon + 1)",
        a.train_until_s,
        train_series.len(),
        validation_series.len()
    );
    std::fs::create_dir_all(a.out).with_context(|| format!("cannot create {}", a.out.display()))?;
    let (mut tuned, mut report) = eventpro_localize::fine_tune(
        model,
        a.refit_normalisation,
        std::slice::from_ref(&train_series),
        std::slice::from_ref(&validation_series),
        &a.train,
        |e| println!("  epoch {:>3}: loss {:.4}  validation {:.4}  {:.1} s", e.epoch, e.train_loss, e.validation_loss, e.seconds),
    )?;
    // The EKF's noise and settings from the validation stretch, as train-lstm does.
    let gps_variance = base.data["calibration_gps_variance"]
        .as_array()
        .and_then(|v| v.iter().map(serde_json::Value::as_f64).collect::<Option<Vec<f64>>>())
        .and_then(|v| <[f64; 3]>::try_from(v).ok())
        .unwrap_or(eventpro_flight::GpsModel::consumer().variance());
    let fusion = FusionParams::new(gps_variance);
    let validation = vec![(
        FlightInputs { grid, rpm: &validation_series.rpm, command: &validation_series.command, gps: &gps },
        validation_series.position.clone(),
    )];
    report.process_variance = eventpro_localize::calibrate_process_variance(&mut tuned, &validation, &fusion, 3)?;
    tuned.fusion = Some(eventpro_localize::tune_fusion(&tuned, &validation, &fusion)?);
    // The validation stretch does not start on the pad: no take-off tuning (fuse.ekf with
    // `takeoff_m` then uses the one above).
    tuned.fusion_takeoff = None;
    // The base model's thrust law is another airframe's: refitted on this flight's start
    // against its reference track (one flight: its scale's prior is the fit's floor), or none.
    let (start, _, _) = flight.series(first.0, until, rate);
    tuned.thrust = match eventpro_localize::ThrustModel::fit(std::slice::from_ref(&start), model_dt, eventpro_localize::thrust::GROUND_M) {
        Ok(t) => {
            println!(
                "thrust model refitted on the flight's start: a_z = {:.4e} Σrpm² {:+.4e} |v_z|v_z {:+.3} m/s², residual σ {:.3} m/s² over {} steps",
                t.coef[0], t.coef[1], t.coef[2], t.residual_sigma_mps2, t.steps
            );
            Some(t)
        }
        Err(e) => {
            eprintln!("warning: no thrust model for this flight ({e}): fuse.ekf's `thrust` will refuse the fine-tuned model");
            None
        }
    };
    let build = super::build_info();
    let data = serde_json::json!({
        "fine_tuned_from": a.model.display().to_string(), "base_data": base.data,
        "tables": a.tables.display().to_string(), "train_until_s": a.train_until_s,
        "train_us": [first.0, split], "validation_us": [split, until], "refit_normalisation": a.refit_normalisation,
        "calibration_gps_variance": gps_variance, "git_revision": build.git_revision, "version": build.version,
    });
    let json = a.out.join("lstm.json");
    SavedModel::save(&tuned, &a.train, &report, data, &json)?;
    let f = tuned.fusion.as_ref();
    println!(
        "fine-tuned on {:.1} s ({} steps), validated on {:.1} s: best epoch {} of {}; EKF process_scale {}, adaptive_window {}, {:?}\n{}",
        (split - first.0) as f64 * 1e-6,
        train_series.len(),
        (until - split) as f64 * 1e-6,
        report.best_epoch,
        report.epochs.len(),
        f.map_or(f64::NAN, |f| f.process_scale),
        f.map_or(f64::NAN, |f| f.adaptive_window),
        f.map(|f| f.model_use),
        json.display()
    );
    Ok(ExitCode::SUCCESS)
}

//! Fig. 17 and 18a (paper sections 4.2, 5.4, localization) from `fig17_localization` runs
//! (cases `<mission>_<altitude>`, `<mission>_accel_<a>`, `<mission>_50_rtk`) and
//! `fig18_conditions` runs (cases `<mission>_wind_<w>`): (a) mean error of every estimator on
//! the vertical and spiral flights at 50 m, (b) the CDF of our error over altitudes 10-50 m,
//! (c) error against acceleration; Fig. 18a error against wind. The error is the paper's,
//! the mean over axes of the absolute error (`metrics.position_error`).

use std::collections::BTreeMap;
use std::path::Path;

use plotters::prelude::*;

use crate::data::{TrialData, provenance_summary, write_csv};
use crate::fig14::rel;
use crate::fig16::{Line, linear_panel};
use crate::plot::{FONT, labelled_line, plot_err, series_legend};
use crate::{FigureOutput, ReportError};

/// Estimators: source name, label, colour.
const SOURCES: [(&str, &str, RGBColor); 6] = [
    ("ekf_lstm", "Ours (EKF: LSTM + GPS)", RGBColor(31, 119, 180)),
    ("gps", "GPS", RGBColor(214, 39, 40)),
    ("kf_const_velocity", "Const.-velocity KF", RGBColor(255, 127, 14)),
    ("ekf_lstm_takeoff", "Ours + thrust, GPS bias, take-off, holds", RGBColor(23, 190, 207)),
    ("kf_const_velocity_takeoff", "KF + GPS bias, take-off", RGBColor(148, 103, 189)),
    ("lstm_only", "LSTM only", RGBColor(44, 160, 44)),
];

/// The estimators the panels draw: all but the LSTM alone, which drifts off their axes.
fn drawn() -> impl Iterator<Item = &'static (&'static str, &'static str, RGBColor)> {
    SOURCES.iter().filter(|s| s.0 != "lstm_only")
}

/// The figures' CSV header: the case, then each of [`SOURCES`]' error in metres.
fn write_table(csv: &Path, rows: &[Vec<String>]) -> Result<(), ReportError> {
    let names: Vec<String> = SOURCES.iter().map(|s| format!("{}_m", s.0)).collect();
    let header: Vec<&str> = std::iter::once("case").chain(names.iter().map(String::as_str)).collect();
    write_csv(csv, &header, rows)
}

const PAPER17: &str = "**paper**: (a) 0.15 m vertical, 0.87 m spiral at 50 m, GPS worse; MicNest and mmE-Loc (published, not run here) \
                       also worse; (b) 0.93 m average over altitudes, error growing with altitude; (c) error rising slightly with \
                       acceleration, 0.63 m vertical at 4 m/s²; headline: 22 % better than the baselines (real hexacopter, RTK truth).";
const PAPER18: &str = "**paper**: (a) error steady up to 2 m/s wind; (b) below 1.3 m in severe rain.";

/// `(source, [columns])` of every row of a trial's table `name` (`position_summary`: one per
/// source; `position_errors`: one per estimate).
fn source_rows(dir: &Path, name: &str, columns: &[&str]) -> Result<Vec<(String, Vec<f64>)>, ReportError> {
    let path = dir.join(format!("tables/{name}.parquet"));
    let err = |message: String| ReportError::Table { path: path.clone(), message };
    let df = eventpro_graph::table::read_parquet(&path).map_err(|e| err(e.to_string()))?;
    let values = eventpro_graph::table::f64_columns(&df, &path, columns).map_err(|e| err(e.to_string()))?;
    let sources = df.column("source").map_err(|e| err(format!("column `source`: {e}")))?.as_materialized_series().clone();
    let sources = sources.str().map_err(|e| err(e.to_string()))?;
    Ok((0..df.height()).filter_map(|i| Some((sources.get(i)?.to_string(), values.iter().map(|c| c[i]).collect()))).collect())
}

/// `(source, mean_axis_m)` of every row of a trial's table `name` ([`source_rows`]).
fn read_mean_axis(dir: &Path, name: &str) -> Result<Vec<(String, f64)>, ReportError> {
    Ok(source_rows(dir, name, &["mean_axis_m"])?.into_iter().map(|(s, v)| (s, v[0])).collect())
}

fn case(t: &TrialData) -> String {
    t.point.get("case").cloned().unwrap_or_default()
}

/// Mean over the trials (repeats) of a case of each source's error.
fn case_means(trials: &[TrialData], c: &str) -> Result<BTreeMap<String, f64>, ReportError> {
    let mut sums: BTreeMap<String, (f64, usize)> = BTreeMap::new();
    for t in trials.iter().filter(|t| case(t) == c) {
        for (s, v) in read_mean_axis(&t.dir, "position_summary")? {
            let e = sums.entry(s).or_insert((0.0, 0));
            e.0 += v;
            e.1 += 1;
        }
    }
    Ok(sums.into_iter().map(|(s, (v, n))| (s, v / n as f64)).collect())
}

fn cell(v: Option<f64>) -> String {
    v.map_or("—".into(), |v| format!("{v:.2}"))
}

/// `(100 · (1 − ours / other))` %.
fn gain(ours: Option<f64>, other: Option<f64>) -> String {
    match (ours, other) {
        (Some(a), Some(b)) if b > 0.0 => format!("{:+.0} %", 100.0 * (1.0 - a / b)),
        _ => "—".into(),
    }
}

/// Table rows (case, per-source errors) and markdown lines for a list of cases.
fn table(
    trials: &[TrialData],
    cases: &[String],
    rows: &mut Vec<Vec<String>>,
    md: &mut String,
) -> Result<Vec<BTreeMap<String, f64>>, ReportError> {
    let mut all = Vec::new();
    for c in cases {
        let m = case_means(trials, c)?;
        let g = |s: &str| m.get(s).copied();
        let cells: Vec<String> = SOURCES.iter().map(|s| cell(g(s.0))).collect();
        md.push_str(&format!(
            "| {c} | {} | {} | {} | {} |\n",
            cells.join(" | "),
            gain(g("ekf_lstm"), g("gps")),
            gain(g("ekf_lstm"), g("kf_const_velocity")),
            gain(g("ekf_lstm_takeoff"), g("kf_const_velocity_takeoff"))
        ));
        let mut row = vec![c.clone()];
        row.extend(SOURCES.iter().map(|s| g(s.0).map_or(String::new(), |v| format!("{v:.4}"))));
        rows.push(row);
        all.push(m);
    }
    Ok(all)
}

const HEADER: &str = "| case | ours (m) | GPS (m) | const.-velocity KF (m) | ours + thrust, bias, take-off, holds (m) | KF + bias, take-off (m) \
                      | LSTM only (m) | ours vs GPS | ours vs KF | ours + thrust, bias, take-off, holds vs KF + bias, take-off |\n|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n";

/// Cases flown with a receiver other than the consumer preset (`_rtk`, `_white`).
fn is_other_gps(case: &str) -> bool {
    case.ends_with("_rtk") || case.ends_with("_white")
}

/// Why consumer GPS bounds what any GPS-anchored filter can gain: the expected mean-over-axes
/// error of a fix (bias and white noise, each axis normal) against that of its bias alone,
/// which is what a filter that removed every bit of white noise would still carry.
fn gps_structure_text(with_white_cases: bool) -> String {
    let m = eventpro_flight::GpsModel::consumer();
    let half_normal = (2.0 / std::f64::consts::PI).sqrt();
    let mean_axes = |h: f64, v: f64| half_normal * (2.0 * h + v) / 3.0;
    let [h, _, v] = m.variance();
    let fix = mean_axes(h.sqrt(), v.sqrt());
    let bias = mean_axes(m.bias_sigma_h_m, m.bias_sigma_v_m);
    let mut t = format!(
        "\n*GPS error structure.* The consumer preset's error is a Gauss-Markov bias (σ {} m horizontal, {} m vertical, τ {} s) plus white noise \
         (σ {} / {} m). A fix is expected to be off by {fix:.2} m (mean over axes); its bias alone by {bias:.2} m. A filter anchored to GPS \
         removes the white part; the bias, which drifts over {} s like the drone's own slow motion, it could only average over as long as its \
         motion model holds without GPS, and ours (the LSTM alone) drifts by metres within seconds. So it gains at most about {:.0} % over GPS \
         alone: the paper's 22 % is out of reach with this receiver, for ours and for the constant-velocity KF alike. \
         A known take-off point changes that in part (the `take-off` columns, our extension): a filter that also models the bias knows \
         it at take-off, from the fixes on the pad, and keeps that knowledge only as long as its motion model tells the drone's motion from \
         the bias's drift. A white-acceleration model cannot tell them apart, nor can the learned model (its errors pass into the bias and \
         persist); the rotors' thrust can on the vertical axis, where the bias is largest, for as long as the thrust law's error takes to \
         integrate into metres: seconds on a short vertical flight, not the spiral's minutes (docs/decisions.md, 2026-12-21, session 13). \
         The commands tell it horizontally: while the classifier says the drone hovers, yaws, climbs or descends, the extended filter holds \
         its horizontal velocity at zero (`hold_position_sigma_mps`), so the drift goes to the bias for as long as the drone holds still: \
         the whole of a vertical flight, only its climb and descent on the spiral (docs/decisions.md, 2026-12-24, session 19).",
        m.bias_sigma_h_m,
        m.bias_sigma_v_m,
        m.bias_tau_s,
        m.white_sigma_h_m,
        m.white_sigma_v_m,
        m.bias_tau_s,
        100.0 * (1.0 - bias / fix),
    );
    if with_white_cases {
        t.push_str(
            " The `_white` cases fly the same missions with a receiver of the same total variance per axis and no bias (and the filters told so): \
             there, what a motion model adds shows.",
        );
    }
    t.push_str("\n\n");
    t
}

/// The time span of a trial's estimates, s (first to last row of `position_errors`).
fn estimate_span_s(dir: &Path) -> Result<f64, ReportError> {
    let path = dir.join("tables/position_errors.parquet");
    let t = eventpro_graph::table::read_f64_columns(&path, &["t_us"])
        .map_err(|e| ReportError::Table { path: path.clone(), message: e.to_string() })?;
    let (first, last) = t[0].iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
    Ok(if last >= first { (last - first) * 1e-6 } else { 0.0 })
}

/// Intensities of the acceleration error the floor table lists, m/s²/√Hz.
const FLOOR_ACCELS: [f64; 5] = [0.001, 0.01, 0.03, 0.1, 0.3];

/// Mean over a case's trials of `source`'s per-axis mean absolute error (`position_summary`'s
/// `mean_abs_{x,y,z}_m`), m.
fn case_axis_means(trials: &[TrialData], c: &str, source: &str) -> Result<Option<[f64; 3]>, ReportError> {
    let (mut sum, mut n) = ([0.0; 3], 0usize);
    for t in trials.iter().filter(|t| case(t) == c) {
        let rows = source_rows(&t.dir, "position_summary", &["mean_abs_x_m", "mean_abs_y_m", "mean_abs_z_m"])?;
        let Some((_, v)) = rows.into_iter().find(|(s, _)| s == source) else { continue };
        for k in 0..3 {
            sum[k] += v[k];
        }
        n += 1;
    }
    Ok((n > 0).then(|| sum.map(|v| v / n as f64)))
}

/// The GPS error structure's floor (`eventpro_localize::bound`): for the vertical and spiral
/// flights at 50 m (their measured length), the expected error per axis of the optimal filter
/// started at rest on the pad, against the intensity of its motion model's acceleration error
/// (the vertical axis with the flight's thrust scale learnt from the model's prior, and known);
/// what ours scored per axis; and the intensity the paper's values would need.
fn floor_text(trials: &[TrialData]) -> Result<String, ReportError> {
    use eventpro_localize::bound::{MotionKnowledge, ReceiverAxis, Start, error_floor, largest_accel_sigma, receiver_error};
    let m = eventpro_flight::GpsModel::consumer();
    let axis = |bias_sigma_m, white_sigma_m| ReceiverAxis { bias_sigma_m, bias_tau_s: m.bias_tau_s, white_sigma_m, rate_hz: m.rate_hz };
    let (h, v) = (axis(m.bias_sigma_h_m, m.white_sigma_h_m), axis(m.bias_sigma_v_m, m.white_sigma_v_m));
    let thrust = model_file(trials).and_then(|(_, m)| m).map(|m| m["thrust"].clone());
    let residual = thrust.as_ref().and_then(|t| t["residual_sigma_mps2"].as_f64());
    let prior = thrust.as_ref().and_then(|t| t["scale_sigma"].as_f64()).unwrap_or(0.0);
    let step = 0.1;
    let floor = |r: &ReceiverAxis, a: f64, scale: f64, duration: f64| {
        error_floor(r, MotionKnowledge { accel_sigma_mps2: a, thrust_scale_sigma: scale }, Start::AT_REST, step, duration)
    };
    let mut t = String::from(
        "\n*The floor.* For one axis, linear and Gaussian (the acceleration known up to white noise of intensity σ_a, m/s²/√Hz; on the \
         vertical axis also the flight's thrust scale; the consumer receiver's bias and white noise), the Kalman filter is the best causal \
         estimator there is, and its covariance does not depend on the data: started at rest on the pad, its expected error is a floor for \
         any estimator with a motion model that good, under those idealisations (a thrust of g throughout, Gaussian errors; \
         `eventpro_localize::bound`, and a test checks the filter scores it on simulated flights). Expected absolute error per axis, m:\n\n\
         | flight (length) | axis | GPS alone |",
    );
    for a in FLOOR_ACCELS {
        t.push_str(&format!(" σ_a {a} |"));
    }
    t.push_str(" ours + thrust, bias, take-off, holds (measured) |\n|---|---|---:|");
    t.push_str(&"---:|".repeat(FLOOR_ACCELS.len() + 1));
    t.push('\n');
    let mut needs = Vec::new();
    for (c, paper) in [("vertical_50", 0.15), ("spiral_50", 0.87)] {
        let spans: Vec<f64> = trials.iter().filter(|x| case(x) == c).map(|x| estimate_span_s(&x.dir)).collect::<Result<_, _>>()?;
        let Some(duration) = crate::data::mean(&spans) else { continue };
        let ours = case_axis_means(trials, c, "ekf_lstm_takeoff")?;
        let mut rows: Vec<(String, &ReceiverAxis, f64, Option<f64>)> = vec![("x/y".into(), &h, 0.0, ours.map(|e| (e[0] + e[1]) / 2.0))];
        if prior > 0.0 {
            rows.push((format!("z, thrust scale ±{:.2} %", 100.0 * prior), &v, prior, ours.map(|e| e[2])));
            rows.push(("z, thrust scale known".into(), &v, 0.0, None));
        } else {
            // A model without a thrust fit's spread: no scale to learn.
            rows.push(("z".into(), &v, 0.0, ours.map(|e| e[2])));
        }
        for (name, r, scale, measured) in rows {
            t.push_str(&format!("| {c} ({duration:.0} s) | {name} | {:.2} |", receiver_error(r)));
            for a in FLOOR_ACCELS {
                t.push_str(&format!(" {:.2} |", floor(r, a, scale, duration)));
            }
            t.push_str(&format!(" {} |\n", measured.map_or(String::new(), |e| format!("{e:.2}"))));
        }
        // The paper's mean over axes with x/y perfect: z alone at three times it.
        let z_alone = |scale| largest_accel_sigma(3.0 * paper, |a| floor(&v, a, scale, duration));
        let every_axis = largest_accel_sigma(paper, |a| (2.0 * floor(&h, a, 0.0, duration) + floor(&v, a, prior, duration)) / 3.0);
        let show = |a: Option<f64>| match a {
            None => "no σ_a down to 1e-4 reaches it".to_string(),
            Some(a) if a >= 10.0 => "any σ_a does".to_string(),
            Some(a) => format!("σ_a ≤ {a:.4}"),
        };
        needs.push(format!(
            "{c}'s {paper} m, on every axis: {}; with x/y perfect (z ≤ {:.2} m): {} (thrust scale known: {})",
            show(every_axis),
            3.0 * paper,
            show(z_alone(prior)),
            show(z_alone(0.0))
        ));
    }
    t.push_str(&format!("\nThe paper's values: {}.", needs.join("; ")));
    if let Some(r) = residual {
        t.push_str(&format!(
            " The model's thrust law leaves the vertical acceleration a residual of {r:.3} m/s² per {step} s step about each training \
             flight's own scale: an intensity of {:.3} if it were white (it is nearly so).",
            r * step.sqrt()
        ));
    }
    t.push_str(
        " No filter with this receiver and this knowledge of the drone gets below the floor: the bias drifts like slow motion, and a flight's \
         own thrust scale (its mass and rotor constant) is a constant acceleration error only the biased fixes reveal. Horizontally the \
         commands' holds act as a motion model of nearly zero error while the drone holds still, which is why the vertical flight's x/y \
         error is a tenth of a metre; nothing like it holds the altitude. A receiver whose error is mostly white (the `_white` cases) or \
         RTK changes that.\n\n",
    );
    Ok(t)
}

fn sorted_cases(trials: &[TrialData], keep: impl Fn(&str) -> bool) -> Vec<String> {
    let mut c: Vec<String> = trials.iter().map(case).filter(|c| keep(c)).collect();
    c.sort_by(|a, b| {
        let num = |s: &str| s.rsplit('_').next().and_then(|x| x.parse::<f64>().ok()).unwrap_or(f64::NAN);
        (a.split('_').next(), num(a)).partial_cmp(&(b.split('_').next(), num(b))).unwrap_or(std::cmp::Ordering::Equal)
    });
    c.dedup();
    c
}

fn series(maps: &[BTreeMap<String, f64>], source: &str) -> Vec<(usize, f64)> {
    maps.iter().enumerate().filter_map(|(i, m)| m.get(source).map(|v| (i, *v))).collect()
}

/// What trained the model of a trial's `fuse.ekf` (the first `model_file` of its resolved
/// graph, a path relative to where it was run, as the report is).
fn model_file(trials: &[TrialData]) -> Option<(String, Option<serde_json::Value>)> {
    let graph = std::fs::read_to_string(trials.first()?.dir.join("graph.resolved.yaml")).unwrap_or_default();
    let path =
        graph.lines().filter_map(|l| l.trim().strip_prefix("model_file: ")).find(|p| p.ends_with(".json"))?.trim_matches('"').to_string();
    let model = std::fs::read_to_string(&path).ok().and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok());
    Some((path, model))
}

fn model_text(trials: &[TrialData]) -> String {
    let Some((path, model)) = model_file(trials) else { return String::new() };
    let Some(m) = model else {
        return format!("Trajectory model: `{path}` (not readable from here).\n\n");
    };
    let flights = m["data"]["flights"].as_array().map_or(0, Vec::len);
    format!(
        "Trajectory model: `{path}`: trained by eventpro at git revision `{}` on {flights} simulated flights ({} for validation), \
         {} epochs (best {}), hidden {}, history {} and horizon {} steps at {} Hz, commands {}; closed-loop process noise σ {} m per step; {}.\n\n",
        m["data"]["git_revision"].as_str().unwrap_or("?"),
        m["data"]["flights"].as_array().map_or(0, |f| f.iter().filter(|x| x["set"] == "validation").count()),
        m["report"]["epochs"].as_array().map_or(0, Vec::len),
        m["report"]["best_epoch"],
        m["config"]["hidden"],
        m["config"]["history"],
        m["config"]["horizon"],
        m["config"]["rate_hz"],
        m["config"]["use_commands"],
        m["process_variance"].as_array().map_or("?".into(), |v| v
            .iter()
            .map(|x| format!("{:.3}", x.as_f64().unwrap_or(f64::NAN).sqrt()))
            .collect::<Vec<_>>()
            .join(" / ")),
        match m.get("fusion").filter(|f| !f.is_null()) {
            Some(f) => format!(
                "EKF settings tuned on the validation flights: process_scale {}, adaptive_window {}, model_use {} (validation error {:.3} m, untuned {:.3} m)",
                f["process_scale"],
                f["adaptive_window"],
                f["model_use"].as_str().unwrap_or("?"),
                f["validation_error_m"].as_f64().unwrap_or(f64::NAN),
                f["untuned_error_m"].as_f64().unwrap_or(f64::NAN)
            ),
            None => "EKF settings not tuned (a model from before tuning)".into(),
        },
    ) + &match m.get("fusion_takeoff").filter(|f| !f.is_null()) {
        Some(f) => format!(
            "With the thrust model, the GPS bias, the take-off point and the commands' holds (`ekf_lstm_takeoff`), tuned the same way: process_scale {}, adaptive_window {}, \
             model_use {} (validation error {:.3} m, untuned {:.3} m).\n\n",
            f["process_scale"],
            f["adaptive_window"],
            f["model_use"].as_str().unwrap_or("?"),
            f["validation_error_m"].as_f64().unwrap_or(f64::NAN),
            f["untuned_error_m"].as_f64().unwrap_or(f64::NAN)
        ),
        None => String::new(),
    } + &match m.get("thrust").filter(|t| !t.is_null()) {
        Some(t) => {
            let c = |k: usize| t["coef"][k].as_f64().unwrap_or(f64::NAN);
            let residual = t["residual_sigma_mps2"].as_f64().unwrap_or(f64::NAN);
            match t.get("scale_sigma").and_then(serde_json::Value::as_f64) {
                Some(spread) => format!(
                    "Thrust model (fitted on the training flights' airborne steps, a slope per flight, g fixed): a_z = {:.4e} Σrpm² {:+.4e} \
                     |v_z| v_z {:+.3} m/s²; flights' thrust scales ±{:.2} % (the EKF's prior for a flight's own, at least {:.0} %); residual σ \
                     {residual:.3} m/s² about each flight's scale, {:.3} m/s² with all at the mean; over {} steps.\n\n",
                    c(0),
                    c(1),
                    c(2),
                    100.0 * spread,
                    100.0 * eventpro_localize::thrust::MIN_SCALE_SIGMA,
                    t["common_scale_residual_mps2"].as_f64().unwrap_or(f64::NAN),
                    t["steps"]
                ),
                // A model fitted before flights had their own slopes: one slope, a free constant.
                None => format!(
                    "Thrust model (fitted on the training flights' airborne steps, one slope for all): a_z = {:.4e} Σrpm² {:+.4e} |v_z| v_z \
                     {:+.3} m/s², residual σ {residual:.3} m/s² over {} steps.\n\n",
                    c(0),
                    c(1),
                    c(2),
                    t["steps"]
                ),
            }
        }
        None => String::new(),
    }
}

pub fn build(trials: &[TrialData], out: &Path) -> Result<FigureOutput, ReportError> {
    let name = "fig17_localization";
    let png = out.join("figures").join(format!("{name}.png"));
    let csv = out.join("data").join(format!("{name}.csv"));
    let mut rows = Vec::new();
    let mut md = format!("## Fig. 17 — localization\n\n![Fig. 17]({})\n\n{}\n\n", rel("figures", &png), provenance_summary(trials));
    md.push_str(&model_text(trials));
    md.push_str(
        "Mean error over axes, `(|e_x| + |e_y| + |e_z|) / 3`, against the simulator's truth, consumer GPS unless the case says `rtk` or `white`.\n\n",
    );
    md.push_str(HEADER);
    let at50 = sorted_cases(trials, |c| c == "vertical_50" || c == "spiral_50");
    let a = table(trials, &at50, &mut rows, &mut md)?;
    let rtk = sorted_cases(trials, |c| c.ends_with("_rtk"));
    table(trials, &rtk, &mut rows, &mut md)?;
    let white = sorted_cases(trials, |c| c.ends_with("_white"));
    table(trials, &white, &mut rows, &mut md)?;
    let altitudes = sorted_cases(trials, |c| !c.contains("accel") && !is_other_gps(c) && c != "vertical_50" && c != "spiral_50");
    let b = table(trials, &altitudes, &mut rows, &mut md)?;
    let accels = sorted_cases(trials, |c| c.contains("_accel_"));
    let by_accel = table(trials, &accels, &mut rows, &mut md)?;
    // The mean improvement over every case of this figure, consumer GPS.
    let consumer: Vec<&BTreeMap<String, f64>> = a.iter().chain(&b).chain(&by_accel).collect();
    let improvement = |ours: &str, other: &str| {
        let g: Vec<f64> = consumer.iter().filter_map(|m| Some(1.0 - m.get(ours)? / m.get(other)?)).collect();
        (!g.is_empty()).then(|| 100.0 * g.iter().sum::<f64>() / g.len() as f64)
    };
    let percent = |ours: &str, other: &str| improvement(ours, other).map_or("—".into(), |v| format!("{v:+.1} %"));
    md.push_str(&format!(
        "\nMean over the consumer-GPS cases: ours against GPS alone {}, against the constant-velocity KF {}. With the rotors' thrust driving \
         the vertical axis, the GPS bias modelled from the take-off point and the commands holding the horizontal velocity: ours against GPS {}, against the KF {}, against the KF given the \
         same bias model and take-off point {}.\n",
        percent("ekf_lstm", "gps"),
        percent("ekf_lstm", "kf_const_velocity"),
        percent("ekf_lstm_takeoff", "gps"),
        percent("ekf_lstm_takeoff", "kf_const_velocity"),
        percent("ekf_lstm_takeoff", "kf_const_velocity_takeoff"),
    ));
    md.push_str(&gps_structure_text(!white.is_empty()));
    md.push_str(&floor_text(trials)?);

    // (b) CDF over the altitude cases, pooled, of ours, GPS and the KF.
    let mut pooled: BTreeMap<String, Vec<f64>> = BTreeMap::new();
    for t in trials.iter().filter(|t| {
        let c = case(t);
        !c.contains("accel") && !is_other_gps(&c)
    }) {
        for (source, e) in read_mean_axis(&t.dir, "position_errors")? {
            pooled.entry(source).or_default().push(e);
        }
    }
    let mut cdfs: Vec<Cdf> = Vec::new();
    for (source, label, colour) in drawn() {
        let v = pooled.get(*source).map_or(&[][..], Vec::as_slice);
        cdfs.push((label, *colour, eventpro_localize::cdf(v)));
        if *source == "ekf_lstm" && !v.is_empty() {
            md.push_str(&format!(
                "Ours over every altitude (10-50 m, both missions): mean {:.2} m.\n",
                v.iter().sum::<f64>() / v.len() as f64
            ));
        }
    }
    write_table(&csv, &rows)?;
    {
        let root = BitMapBackend::new(&png, (1800, 560)).into_drawing_area();
        let err = plot_err(name);
        root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
        let panels = root.split_evenly((1, 3));
        let names: Vec<String> = at50.clone();
        // LSTM-only drifts by tens of metres: its numbers are in the table, not on this axis.
        let lines: Vec<Line> = drawn().map(|(s, l, c)| (*l, *c, series(&a, s))).collect();
        linear_panel(&panels[0], "(a) Mean error at 50 m", "flight", "mean error (m)", &names, &lines).map_err(&err)?;
        cdf_panel(&panels[1], "(b) CDF of the error, altitudes 10-50 m", &cdfs).map_err(&err)?;
        // Acceleration 1-4 m/s² per mission; 2 m/s² is the mission's `_50` case.
        let names: Vec<String> = ["1", "2", "3", "4"].iter().map(|s| s.to_string()).collect();
        let mut lines: Vec<OwnedLine> = Vec::new();
        for (mission, shade) in [("vertical", 0u8), ("spiral", 1)] {
            for (source, label, colour) in drawn() {
                let mut pts = Vec::new();
                for (i, a) in names.iter().enumerate() {
                    let c = if a == "2" { format!("{mission}_50") } else { format!("{mission}_accel_{a}") };
                    if let Some(v) = case_means(trials, &c)?.get(*source) {
                        pts.push((i, *v));
                    }
                }
                let c = if shade == 1 { RGBColor(colour.0 / 2, colour.1 / 2, colour.2 / 2) } else { *colour };
                lines.push((format!("{label}, {mission}"), c, pts));
            }
        }
        let lines: Vec<Line> = lines.iter().map(|(l, c, p)| (l.as_str(), *c, p.clone())).collect();
        linear_panel(&panels[2], "(c) Mean error against acceleration (50 m)", "acceleration (m/s²)", "mean error (m)", &names, &lines)
            .map_err(&err)?;
        root.present().map_err(|e| err(e.to_string()))?;
    }
    md.push_str(&format!("\n{PAPER17}\n\nData behind the figure: [`{0}`]({0}).\n", rel("data", &csv)));
    Ok(FigureOutput { name: name.into(), png, csv, markdown: md })
}

/// Fig. 18 from `fig18_conditions` runs (a: wind) and `fig18_rain` runs (b: rain, the speeds
/// from Count Every Rotation on events; cases `rain_<none|slight|moderate|severe>`).
pub fn build_conditions(trials: &[TrialData], rain: &[TrialData], out: &Path) -> Result<FigureOutput, ReportError> {
    let name = "fig18_conditions";
    let png = out.join("figures").join(format!("{name}.png"));
    let csv = out.join("data").join(format!("{name}.csv"));
    let mut rows = Vec::new();
    let mut md =
        format!("## Fig. 18 — robustness of localization\n\n![Fig. 18]({})\n\n{}\n\n", rel("figures", &png), provenance_summary(trials));
    md.push_str(HEADER);
    let winds = sorted_cases(trials, |c| c.contains("_wind_"));
    let w = table(trials, &winds, &mut rows, &mut md)?;
    let levels: Vec<String> = ["none", "slight", "moderate", "severe"]
        .iter()
        .map(|l| format!("rain_{l}"))
        .filter(|c| rain.iter().any(|t| case(t) == *c))
        .collect();
    let r = table(rain, &levels, &mut rows, &mut md)?;
    write_table(&csv, &rows)?;
    {
        let root = BitMapBackend::new(&png, (1400, 560)).into_drawing_area();
        let err = plot_err(name);
        root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
        let panels = root.split_evenly((1, 2));
        let lines: Vec<Line> = drawn().map(|(s, l, c)| (*l, *c, series(&w, s))).collect();
        linear_panel(&panels[0], "(a) Mean error against wind", "case", "mean error (m)", &winds, &lines).map_err(&err)?;
        let lines: Vec<Line> = drawn().map(|(s, l, c)| (*l, *c, series(&r, s))).collect();
        linear_panel(&panels[1], "(b) Mean error in rain (speeds from events)", "rain", "mean error (m)", &levels, &lines).map_err(&err)?;
        root.present().map_err(|e| err(e.to_string()))?;
    }
    if rain.is_empty() {
        md.push_str("\nFig. 18b (rain): no `fig18_rain` runs.\n");
    } else {
        let rmae: Vec<String> = levels
            .iter()
            .map(|c| {
                let v: Vec<f64> = rain.iter().filter(|t| case(t) == *c).filter_map(|t| t.rmae("cmax")).collect();
                let m = (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64);
                format!("{} {}", c.trim_start_matches("rain_"), m.map_or("—".into(), |m| format!("{m:.2} %")))
            })
            .collect();
        md.push_str(&format!(
            "\n*Rain* (`fig18_rain`, the `rain_` rows): the camera on the pad, Count Every Rotation on the simulated events (rain streaks included) gives \
             the rotor speeds that the commands and the LSTM use; the flight is Fig. 16's events flight (six motions at Slow speed from 15 m up). \
             Count Every Rotation's RMAE by rain: {}. {}\n",
            rmae.join(", "),
            provenance_summary(rain)
        ));
    }
    md.push_str(&format!("\n{PAPER18}\n\nData behind the figure: [`{0}`]({0}).\n", rel("data", &csv)));
    Ok(FigureOutput { name: name.into(), png, csv, markdown: md })
}

/// A line with an owned label.
type OwnedLine = (String, RGBColor, Vec<(usize, f64)>);

type Cdf<'a> = (&'a str, RGBColor, Vec<(f64, f64)>);

fn cdf_panel(area: &DrawingArea<BitMapBackend, plotters::coord::Shift>, title: &str, cdfs: &[Cdf]) -> Result<(), String> {
    let hi = cdfs.iter().flat_map(|c| c.2.iter().map(|p| p.0)).fold(0.0f64, f64::max).max(1e-3);
    let mut chart = ChartBuilder::on(area)
        .caption(title, (FONT, 22))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d(0f64..hi * 1.05, 0f64..1.0)
        .map_err(|e| e.to_string())?;
    chart.configure_mesh().x_desc("mean error (m)").y_desc("CDF").label_style((FONT, 15)).draw().map_err(|e| e.to_string())?;
    for (label, colour, pts) in cdfs {
        labelled_line(&mut chart, pts.clone(), label, *colour)?;
    }
    series_legend(&mut chart)
}

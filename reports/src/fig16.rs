//! Fig. 16 and Table 1 (paper sections 4.1, 5.3, command inference) from `fig16_commands`
//! runs (cases `distance_<m>` and `class_<name>`): (a) the SVM's confusion matrix at 20 m,
//! (b) the per-window latency of features + SVM prediction against distance, (c) SVM
//! accuracy against the Table 1 speed class (also with the `body_history` features, cases
//! `body_history_class_<c>`), (d) mean per-class precision of the four
//! classifiers at every distance. Table 1 is rendered from the speed bins the simulator drew
//! from and the speeds its flights actually flew.

use std::collections::BTreeMap;
use std::path::Path;

use eventpro_flight::SpeedClass;
use plotters::prelude::*;

use crate::data::{TrialData, fmt, median, provenance_summary, write_csv};
use crate::fig14::rel;
use crate::plot::{FONT, labelled_line, plot_err, series_legend};
use crate::{FigureOutput, ReportError};

const MOTIONS: [&str; 6] = eventpro_flight::Motion::NAMES;
const MODELS: [(&str, &str, RGBColor); 4] = [
    ("svm", "SVM", RGBColor(31, 119, 180)),
    ("tree", "Decision tree", RGBColor(255, 127, 14)),
    ("knn", "KNN", RGBColor(44, 160, 44)),
    ("nb", "Naive Bayes", RGBColor(214, 39, 40)),
];

/// A variant of the distance cases: cases `<prefix>_<m>`.
struct Variant {
    prefix: &'static str,
    /// Its line in panel (d) and its rows in the table.
    line: &'static str,
    row: &'static str,
    colour: RGBColor,
    /// Its paragraph under the table.
    doc: &'static str,
    /// Whether panel (a) may show it (not for conditions other than the figure's).
    reference: bool,
}

const HISTORY_LINE: &str = "SVM, body signals + 2 s history, 1 s windows";
const HISTORY_COLOUR: RGBColor = RGBColor(23, 190, 207);
const HISTORY_ROW: &str = "steady span, body signals, 2 s history, 1 s windows every 0.5 s, episode folds";

const VARIANTS: [Variant; 4] = [
    Variant {
        prefix: "steady",
        line: "SVM, steady span",
        row: "steady span",
        colour: BLACK,
        doc: "*Steady span*: the windows of each episode's cruise only (the classifiers' `span: steady`), without the acceleration, deceleration and settling hover. The paper does not say whether its samples include those transients; in them, stopping a climb asks the rotors for the same thrust change as starting a descent (and stopping a forward pitch as starting a backward one), so a window alone cannot tell them apart. The rows without it use whole episodes.",
        reference: true,
    },
    Variant {
        prefix: "body",
        line: "SVM, steady span, body signals",
        row: "steady span, body signals",
        colour: RGBColor(148, 103, 189),
        doc: "*Body signals* (our extension): the steady windows described not by each rotor's squared speed but by what the controller commands through them, mixed by the airframe's rotor layout: the collective and the roll, pitch and yaw torque shares (`signals: body`), each by its mean and standard deviation only (`statistics: [mean, std]`). Per rotor, the yaw signature (a few per cent between the clockwise and counter-clockwise rotors) hides under the front-back gradient that the wind puts on the rotors; in the alternating yaw sum that gradient cancels. The paper's five features per rotor are the rows above.",
        reference: true,
    },
    Variant {
        prefix: "body_history",
        line: HISTORY_LINE,
        row: HISTORY_ROW,
        colour: HISTORY_COLOUR,
        doc: "*2 s history* (our extension): the body-signal windows with each feature's change since the window that ended 2 s earlier appended (`history_ms: [2000]`). It is causal (speeds already measured), so the latency is unchanged. In steady wind a hover and a slow translation ask the rotors for the same thing; how the speeds got there (the ramp into the motion) separates them. These rows take 1 s windows every 0.5 s (`window_ms: 1000`, `hop_ms: 500`; at 50 m a 500 ms window holds 2-3 estimates per rotor) over 67 episodes per motion, and their folds deal whole episodes (`folds_by: segment`): no test window has a window of its own episode, overlapping or not, in the training folds, so a neighbour cannot vouch for it.",
        reference: true,
    },
    Variant {
        prefix: "body_calm",
        line: "SVM, body signals, no wind",
        row: "steady span, body signals, no wind",
        colour: RGBColor(140, 86, 75),
        doc: "*No wind*: the body-signal case flown without wind (the figure's others have 2 m/s). Rotors feel airspeed, not ground speed: in wind, hovering looks like translating at the wind's speed, which is what the body-signal rows still confuse.",
        reference: false,
    },
];

const PAPER: &str = "**paper**: (a) SVM above 89 % on every motion, 96.5 % overall; (b) latency below 5.5 ms, falling with distance; \
                     (c) accuracy rising with speed; (d) precision SVM ~91 %, DT ~89 %, KNN ~88 %, NB ~83 % (real hexacopter flights).";

/// A confusion matrix, rows true, columns predicted, in `MOTIONS` order.
type Matrix = [[u64; 6]; 6];

fn read_confusion(dir: &Path, model: &str) -> Result<Option<Matrix>, ReportError> {
    let path = dir.join(format!("tables/confusion_{model}.parquet"));
    if !path.exists() {
        return Ok(None);
    }
    let err = |message: String| ReportError::Table { path: path.clone(), message };
    let df = eventpro_graph::table::read_parquet(&path).map_err(|e| err(e.to_string()))?;
    let col = |n: &str| df.column(n).map(|c| c.as_materialized_series().clone()).map_err(|e| err(format!("column `{n}`: {e}")));
    let (m, p, c) = (col("motion")?, col("predicted")?, col("count")?);
    let (m, p, c) =
        (m.str().map_err(|e| err(e.to_string()))?, p.str().map_err(|e| err(e.to_string()))?, c.u64().map_err(|e| err(e.to_string()))?);
    let mut out = [[0u64; 6]; 6];
    let idx = |s: Option<&str>| s.and_then(|s| MOTIONS.iter().position(|x| *x == s));
    for i in 0..df.height() {
        if let (Some(a), Some(b), Some(n)) = (idx(m.get(i)), idx(p.get(i)), c.get(i)) {
            out[a][b] += n;
        }
    }
    Ok(Some(out))
}

/// A line's points: (category index, value) where there is a value.
fn present(values: &[Option<f64>]) -> Vec<(usize, f64)> {
    values.iter().enumerate().filter_map(|(i, v)| v.map(|v| (i, v))).collect()
}

fn accuracy(m: &Matrix) -> Option<f64> {
    let total: u64 = m.iter().flatten().sum();
    (total > 0).then(|| 100.0 * (0..6).map(|i| m[i][i]).sum::<u64>() as f64 / total as f64)
}

/// Mean over the classes present of precision (%).
fn mean_precision(m: &Matrix) -> Option<f64> {
    let p: Vec<f64> = (0..6)
        .filter_map(|c| {
            let predicted: u64 = (0..6).map(|r| m[r][c]).sum();
            (predicted > 0).then(|| 100.0 * m[c][c] as f64 / predicted as f64)
        })
        .collect();
    (!p.is_empty()).then(|| p.iter().sum::<f64>() / p.len() as f64)
}

/// A float column of a trial's table; empty when the table does not exist.
fn read_f64s(dir: &Path, table: &str, column: &str) -> Result<Vec<f64>, ReportError> {
    let path = dir.join(format!("tables/{table}.parquet"));
    if !path.exists() {
        return Ok(Vec::new());
    }
    let mut columns = eventpro_graph::table::read_f64_columns(&path, &[column])
        .map_err(|e| ReportError::Table { path: path.clone(), message: e.to_string() })?;
    Ok(columns.pop().unwrap_or_default())
}

fn read_latencies(dir: &Path) -> Result<Vec<f64>, ReportError> {
    read_f64s(dir, "command_predictions_svm", "latency_us")
}

/// Fig. 16b's events point: the median end-to-end latency (ms) of `fig16_events`' windows and
/// the median camera-to-drone distance over its flights (m; the camera sits on the pad).
fn events_point(events: &[TrialData]) -> Result<Option<(f64, f64)>, ReportError> {
    let (mut latency, mut altitude) = (Vec::new(), Vec::new());
    for t in events {
        latency.extend(read_f64s(&t.dir, "command_predictions", "latency_us")?);
        altitude.extend(read_f64s(&t.dir, "flight_truth", "z")?);
    }
    Ok(median(&latency).zip(median(&altitude)).map(|(l, d)| (l / 1000.0, d)))
}

/// Flown speeds per (class, unit): the `motions` table's |speed| range.
fn flown_speeds(trials: &[TrialData]) -> BTreeMap<(String, String), (f64, f64)> {
    let mut out: BTreeMap<(String, String), (f64, f64)> = BTreeMap::new();
    for t in trials {
        let Ok(df) = eventpro_graph::table::read_parquet(&t.dir.join("tables/motions.parquet")) else { continue };
        let (Ok(c), Ok(s), Ok(u)) = (df.column("speed_class"), df.column("speed"), df.column("unit")) else { continue };
        let (Ok(c), Ok(s), Ok(u)) = (c.as_materialized_series().str(), s.as_materialized_series().f64(), u.as_materialized_series().str())
        else {
            continue;
        };
        for i in 0..df.height() {
            if let (Some(c), Some(s), Some(u)) = (c.get(i), s.get(i), u.get(i))
                && !u.is_empty()
            {
                let e = out.entry((c.to_string(), u.to_string())).or_insert((f64::INFINITY, 0.0));
                *e = (e.0.min(s.abs()), e.1.max(s.abs()));
            }
        }
    }
    out
}

/// Fig. 16 from `fig16_commands` trials, with `fig16_events` trials (if any) as the events
/// point of panel (b) and a paragraph of their own.
pub fn build(trials: &[TrialData], events: &[TrialData], out: &Path) -> Result<FigureOutput, ReportError> {
    let name = "fig16_commands";
    let png = out.join("figures").join(format!("{name}.png"));
    let csv = out.join("data").join(format!("{name}.csv"));
    let case = |t: &TrialData| t.point.get("case").cloned().unwrap_or_default();
    let by_case = |c: &str| trials.iter().filter(|t| case(t) == c).collect::<Vec<_>>();
    // Pooled over the trials of a case (repeats).
    let matrix = |c: &str, model: &str| -> Result<Option<Matrix>, ReportError> {
        let mut sum: Option<Matrix> = None;
        for t in by_case(c) {
            if let Some(m) = read_confusion(&t.dir, model)? {
                let s = sum.get_or_insert([[0; 6]; 6]);
                for i in 0..6 {
                    for j in 0..6 {
                        s[i][j] += m[i][j];
                    }
                }
            }
        }
        Ok(sum)
    };
    let mut distances: Vec<f64> = trials.iter().filter_map(|t| case(t).strip_prefix("distance_").and_then(|d| d.parse().ok())).collect();
    distances.sort_by(f64::total_cmp);
    distances.dedup();
    let classes: Vec<&str> = ["slow", "moderate", "fast"].into_iter().filter(|c| !by_case(&format!("class_{c}")).is_empty()).collect();
    // Variants of the distance cases, `<prefix>_<m>`: the same classifiers on other windows or
    // features (see VARIANTS).
    let variants: Vec<(&Variant, Vec<(usize, f64)>)> = VARIANTS
        .iter()
        .map(|v| {
            let at: Vec<(usize, f64)> = distances
                .iter()
                .enumerate()
                .filter(|(_, d)| !by_case(&format!("{}_{d}", v.prefix)).is_empty())
                .map(|(i, d)| (i, *d))
                .collect();
            (v, at)
        })
        .filter(|(_, at)| !at.is_empty())
        .collect();
    let mut rows = Vec::new();
    let mut precision: Vec<Vec<Option<f64>>> = vec![Vec::new(); MODELS.len()];
    let mut latency_ms = Vec::new();
    let mut accuracy_by_distance = Vec::new();
    for &d in &distances {
        let c = format!("distance_{d}");
        for (k, (model, _, _)) in MODELS.iter().enumerate() {
            let m = matrix(&c, model)?;
            let (acc, prec) = (m.as_ref().and_then(accuracy), m.as_ref().and_then(mean_precision));
            precision[k].push(prec);
            if *model == "svm" {
                accuracy_by_distance.push(acc);
            }
            rows.push(vec![c.clone(), model.to_string(), fmt(acc), fmt(prec), String::new()]);
        }
        let lat: Vec<f64> = by_case(&c).iter().map(|t| read_latencies(&t.dir)).collect::<Result<Vec<_>, _>>()?.concat();
        let l = median(&lat).map(|v| v / 1000.0);
        latency_ms.push(l);
        rows.push(vec![c.clone(), "svm".into(), String::new(), String::new(), fmt(l)]);
    }
    // Per variant: (distance index, distance, SVM accuracy) and the SVM's precision points.
    let mut variant_accuracy: Vec<Vec<(usize, f64, Option<f64>)>> = Vec::new();
    let mut variant_precision: Vec<Vec<(usize, f64)>> = Vec::new();
    for (v, at) in &variants {
        let (mut accs, mut precs) = (Vec::new(), Vec::new());
        for &(i, d) in at {
            let c = format!("{}_{d}", v.prefix);
            for (model, _, _) in MODELS {
                let m = matrix(&c, model)?;
                let (acc, prec) = (m.as_ref().and_then(accuracy), m.as_ref().and_then(mean_precision));
                if model == "svm" {
                    accs.push((i, d, acc));
                    precs.extend(prec.map(|p| (i, p)));
                }
                rows.push(vec![c.clone(), model.to_string(), fmt(acc), fmt(prec), String::new()]);
            }
        }
        variant_accuracy.push(accs);
        variant_precision.push(precs);
    }
    let events_point = events_point(events)?;
    if let Some((l, d)) = events_point {
        rows.push(vec![format!("events_{d:.1}"), "svm".into(), String::new(), String::new(), format!("{l:.3}")]);
    }
    let mut accuracy_by_class = Vec::new();
    // `body_history_class_<c>`: the same classes with the body_history variant's features.
    let mut history_by_class = Vec::new();
    for c in &classes {
        for (case, into) in [(format!("class_{c}"), &mut accuracy_by_class), (format!("body_history_class_{c}"), &mut history_by_class)] {
            let m = matrix(&case, "svm")?;
            let acc = m.as_ref().and_then(accuracy);
            into.push(acc);
            if m.is_some() {
                rows.push(vec![case, "svm".into(), fmt(acc), fmt(m.as_ref().and_then(mean_precision)), String::new()]);
            }
        }
    }
    write_csv(&csv, &["case", "model", "accuracy_pct", "mean_precision_pct", "latency_p50_ms"], &rows)?;
    // Panel (a): at 20 m (else the nearest distance), the last variant run there, else the
    // plain distance case; its title names it.
    let reference_distance = distances.iter().copied().min_by(|a, b| (a - 20.0).abs().total_cmp(&(b - 20.0).abs())).unwrap_or(20.0);
    let reference = variants
        .iter()
        .rev()
        .find(|(v, at)| v.reference && at.iter().any(|&(_, d)| d == reference_distance))
        .map_or(format!("distance_{reference_distance}"), |(v, _)| format!("{}_{reference_distance}", v.prefix));
    let confusion = matrix(&reference, "svm")?.unwrap_or([[0; 6]; 6]);

    {
        let root = BitMapBackend::new(&png, (1400, 1100)).into_drawing_area();
        let err = plot_err(name);
        root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
        let panels = root.split_evenly((2, 2));
        confusion_panel(&panels[0], &format!("(a) SVM confusion ({reference}), % of true"), &confusion).map_err(&err)?;
        let names: Vec<String> = distances.iter().map(|d| format!("{d}")).collect();
        let lat = present(&latency_ms);
        let mut lines: Vec<Line> = vec![("SVM, measured speeds", MODELS[0].2, lat)];
        // The events point sits at the distance category nearest its median distance.
        let events_label = events_point.map(|(_, d)| format!("SVM on Count Every Rotation from events (median {d:.1} m)"));
        if let (Some((l, d)), Some(label)) = (events_point, events_label.as_deref()) {
            let nearest = distances.iter().enumerate().min_by(|a, b| (a.1 - d).abs().total_cmp(&(b.1 - d).abs())).map(|(i, _)| i);
            if let Some(i) = nearest {
                lines.push((label, RED, vec![(i, l)]));
            }
        }
        linear_panel(&panels[1], "(b) Latency per window (speed + features + SVM), median", "distance (m)", "latency (ms)", &names, &lines)
            .map_err(&err)?;
        let cnames: Vec<String> = classes.iter().map(|c| c.to_string()).collect();
        let mut by_class: Vec<Line> = vec![("SVM", MODELS[0].2, present(&accuracy_by_class))];
        if history_by_class.iter().any(Option::is_some) {
            by_class.push((HISTORY_LINE, HISTORY_COLOUR, present(&history_by_class)));
        }
        linear_panel(&panels[2], "(c) SVM accuracy by speed class (20 m)", "Table 1 speed class", "accuracy (%)", &cnames, &by_class)
            .map_err(&err)?;
        let mut series: Vec<Line> = MODELS.iter().zip(&precision).map(|((_, label, colour), p)| (*label, *colour, present(p))).collect();
        for ((v, _), p) in variants.iter().zip(&variant_precision) {
            series.push((v.line, v.colour, p.clone()));
        }
        linear_panel(&panels[3], "(d) Mean per-class precision", "distance (m)", "precision (%)", &names, &series).map_err(&err)?;
        root.present().map_err(|e| err(e.to_string()))?;
    }

    let mut md = format!("## Fig. 16 — command inference\n\n![Fig. 16]({})\n\n{}\n\n", rel("figures", &png), provenance_summary(trials));
    md.push_str("| case | SVM accuracy (%) | DT precision (%) | KNN precision (%) | NB precision (%) | SVM precision (%) | latency p50 (ms) |\n|---|---:|---:|---:|---:|---:|---:|\n");
    for (i, d) in distances.iter().enumerate() {
        let p = |k: usize| precision[k][i].map_or("—".into(), |v| format!("{v:.1}"));
        md.push_str(&format!(
            "| {d} m | {} | {} | {} | {} | {} | {} |\n",
            accuracy_by_distance[i].map_or("—".into(), |v| format!("{v:.1}")),
            p(1),
            p(2),
            p(3),
            p(0),
            latency_ms[i].map_or("—".into(), |v| format!("{v:.3}"))
        ));
    }
    for ((v, _), accs) in variants.iter().zip(&variant_accuracy) {
        for &(_, d, a) in accs {
            md.push_str(&format!("| {d} m, {} | {} | | | | | |\n", v.row, a.map_or("—".into(), |v| format!("{v:.1}"))));
        }
    }
    for (c, a) in classes.iter().zip(&accuracy_by_class) {
        md.push_str(&format!("| {c} (20 m) | {} | | | | | |\n", a.map_or("—".into(), |v| format!("{v:.1}"))));
    }
    for (c, a) in classes.iter().zip(&history_by_class) {
        if let Some(a) = a {
            md.push_str(&format!("| {c} (20 m), {HISTORY_ROW} | {a:.1} | | | | | |\n"));
        }
    }
    md.push_str("\nPer-motion recall of the SVM (");
    md.push_str(&reference);
    md.push_str("): ");
    let recalls: Vec<String> = (0..6)
        .map(|i| {
            let n: u64 = confusion[i].iter().sum();
            format!("{} {}", MOTIONS[i], if n > 0 { format!("{:.1} %", 100.0 * confusion[i][i] as f64 / n as f64) } else { "—".into() })
        })
        .collect();
    md.push_str(&recalls.join(", "));
    md.push_str(".\n\n");
    for (v, _) in &variants {
        md.push_str(v.doc);
        md.push_str("\n\n");
    }
    md.push_str("Latency is end to end from the window's last speed estimate: that estimate's own latency (speed.measured reports our measured Count Every Rotation CPU time per estimate, 0.65 ms; Count Every Rotation on events reports its real wall-clock latency) plus features and SVM prediction on one core; it excludes the wait for the window to fill.\n\n");
    md.push_str("**Table 1** — the speed classes the simulator draws from, and the speeds flown:\n\n| class | translation (m/s) | yaw (deg/s) | flown translation | flown yaw |\n|---|---|---|---|---|\n");
    let flown = flown_speeds(trials);
    for c in SpeedClass::ALL {
        let (t, y) = (c.translation_mps(), c.yaw_dps());
        let f =
            |unit: &str| flown.get(&(c.name().to_string(), unit.to_string())).map_or("—".into(), |r| format!("{:.2}-{:.2}", r.0, r.1));
        md.push_str(&format!("| {} | {}-{} | {}-{} | {} | {} |\n", c.name(), t.0, t.1, y.0, y.1, f("m/s"), f("deg/s")));
    }
    md.push_str(&format!("\n(Table 1 of the paper: Slow 0-1 m/s and 0-20 deg/s, Moderate 3-5 and 30-60, Fast 8-10 and 70-100; we draw Slow from 0.25 m/s and 5 deg/s, since 0 is hover.)\n\n{PAPER}\n\nData behind the figure: [`{0}`]({0}).\n", rel("data", &csv)));
    if !events.is_empty() {
        md.push('\n');
        md.push_str(&events_markdown(events)?);
    }
    Ok(FigureOutput { name: name.into(), png, csv, markdown: md })
}

fn confusion_panel(area: &DrawingArea<BitMapBackend, plotters::coord::Shift>, title: &str, m: &Matrix) -> Result<(), String> {
    let mut chart = ChartBuilder::on(area)
        .caption(title, (FONT, 22))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(80)
        .build_cartesian_2d((0u32..5).into_segmented(), (0u32..5).into_segmented())
        .map_err(|e| e.to_string())?;
    let name = |v: &SegmentValue<u32>, flip: bool| match v {
        SegmentValue::CenterOf(i) | SegmentValue::Exact(i) => {
            let k = if flip { 5u32.saturating_sub(*i) } else { *i } as usize;
            MOTIONS.get(k).map(|s| s.to_string()).unwrap_or_default()
        }
        SegmentValue::Last => String::new(),
    };
    chart
        .configure_mesh()
        .disable_mesh()
        .x_label_formatter(&|v| name(v, false))
        .y_label_formatter(&|v| name(v, true))
        .x_desc("predicted")
        .y_desc("true")
        .label_style((FONT, 14))
        .draw()
        .map_err(|e| e.to_string())?;
    for (i, row) in m.iter().enumerate() {
        let n: u64 = row.iter().sum();
        for (j, &c) in row.iter().enumerate() {
            let share = if n > 0 { c as f64 / n as f64 } else { 0.0 };
            let (x, y) = (j as u32, 5 - i as u32);
            let shade = (255.0 * (1.0 - 0.8 * share)) as u8;
            let cell = [(SegmentValue::Exact(x), SegmentValue::Exact(y)), (SegmentValue::Exact(x + 1), SegmentValue::Exact(y + 1))];
            chart.draw_series([Rectangle::new(cell, RGBColor(shade, shade, 255).filled())]).map_err(|e| e.to_string())?;
            let at = (SegmentValue::CenterOf(x), SegmentValue::CenterOf(y));
            chart.draw_series([Text::new(format!("{:.0}", 100.0 * share), at, (FONT, 16))]).map_err(|e| e.to_string())?;
        }
    }
    Ok(())
}

pub(crate) type Line<'a> = (&'a str, RGBColor, Vec<(usize, f64)>);

pub(crate) fn linear_panel(
    area: &DrawingArea<BitMapBackend, plotters::coord::Shift>,
    title: &str,
    x_label: &str,
    y_label: &str,
    names: &[String],
    series: &[Line],
) -> Result<(), String> {
    let hi = series.iter().flat_map(|s| s.2.iter().map(|p| p.1)).fold(0.0f64, f64::max);
    let top = if y_label.contains('%') { 100.0 } else { (hi * 1.2).max(1e-3) };
    let n = names.len().max(1);
    let mut chart = ChartBuilder::on(area)
        .caption(title, (FONT, 22))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d(-0.5f64..(n as f64 - 0.5), 0f64..top)
        .map_err(|e| e.to_string())?;
    let label = |x: &f64| {
        let i = x.round();
        if (x - i).abs() < 1e-6 && i >= 0.0 { names.get(i as usize).cloned().unwrap_or_default() } else { String::new() }
    };
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(n)
        .x_label_formatter(&label)
        .x_desc(x_label)
        .y_desc(y_label)
        .label_style((FONT, 15))
        .draw()
        .map_err(|e| e.to_string())?;
    for (label, colour, pts) in series {
        let p: Vec<(f64, f64)> = pts.iter().map(|&(i, v)| (i as f64, v)).collect();
        labelled_line(&mut chart, p.clone(), label, *colour)?;
        chart.draw_series(p.iter().map(|&q| Circle::new(q, 5, colour.filled()))).map_err(|e| e.to_string())?;
    }
    if series.len() > 1 {
        series_legend(&mut chart)?;
    }
    Ok(())
}

/// Fig. 16b's events point (`fig16_events` runs): Count Every Rotation on the events of a
/// flight, its speeds into the SVM; latency end to end from each window's last batch.
fn events_markdown(trials: &[TrialData]) -> Result<String, ReportError> {
    let mut md = String::from("**Events point** (`fig16_events`: the camera on the pad, Count Every Rotation speeds into the SVM): ");
    let mut parts = Vec::new();
    for t in trials {
        let path = t.dir.join("tables/command_predictions.parquet");
        let err = |message: String| ReportError::Table { path: path.clone(), message };
        let df = eventpro_graph::table::read_parquet(&path).map_err(|e| err(e.to_string()))?;
        let col = |n: &str| df.column(n).map(|c| c.as_materialized_series().clone()).map_err(|e| err(e.to_string()));
        let (lat, speed, m, p) = (col("latency_us")?, col("speed_latency_us")?, col("motion")?, col("predicted")?);
        let lat: Vec<f64> = lat.f64().map_err(|e| err(e.to_string()))?.into_no_null_iter().collect();
        let speed: Vec<f64> = speed.f64().map_err(|e| err(e.to_string()))?.into_no_null_iter().collect();
        let (m, p) = (m.str().map_err(|e| err(e.to_string()))?, p.str().map_err(|e| err(e.to_string()))?);
        let right = (0..df.height()).filter(|&i| m.get(i) == p.get(i)).count();
        let rmae = t.rmae("cmax").map_or("—".into(), |r| format!("{r:.3} %"));
        parts.push(format!(
            "trial `{}`: {} windows, SVM accuracy {:.1} %, latency p50 {} ms (of which the speed estimate {} ms), CER RMAE {rmae}",
            t.trial,
            df.height(),
            100.0 * right as f64 / df.height().max(1) as f64,
            fmt(median(&lat).map(|v| v / 1000.0)),
            fmt(median(&speed).map(|v| v / 1000.0)),
        ));
    }
    md.push_str(&parts.join("; "));
    md.push_str(&format!(". {}\n", provenance_summary(trials)));
    Ok(md)
}

//! Fig. 15 (paper section 5.2.3, robustness): RMAE per method against rotor speed (a),
//! distance (b), view angle (c) and illumination (d), from `fig15_robustness` runs whose
//! cases are named `<axis>_<value>`: `rpm_3000`, `distance_30`, `angle_20`, `lux_100`.

use std::path::Path;

use plotters::prelude::*;

use crate::data::{TrialData, fmt, mean, provenance_summary, write_csv};
use crate::fig14::{RMAE_FLOOR, rel};
use crate::plot::{METHODS, legend, line_panel, plot_err};
use crate::{FigureOutput, ReportError};

/// (axis, panel title, x label).
const AXES: [(&str, &str, &str); 4] = [
    ("rpm", "(a) Rotational speed", "rotor speed (RPM)"),
    ("distance", "(b) Distance", "distance (m)"),
    ("angle", "(c) View angle", "view angle (degrees)"),
    ("lux", "(d) Illumination", "illumination level"),
];

/// The paper's stated values (section 5.2.3), for comparison only.
const PAPER: &str = "**paper**: (a) EventPro best at every speed, RMAE falling slightly with speed; (b) EventPro 0.65 % at 60 m, \
                     Ev-Tach degrading beyond 30 m; (c) all methods worse beyond 40 degrees, EventPro best; (d) at L1 (10 lux): \
                     EventPro 1.12 %, EEPPR 1.95 %, Ev-Tach 4.88 %.";

fn level(lux: f64) -> String {
    format!("L{}", (lux.log10().round() as i64).clamp(0, 9))
}

pub fn build(trials: &[TrialData], out: &Path) -> Result<FigureOutput, ReportError> {
    let name = "fig15_robustness";
    let png = out.join("figures").join(format!("{name}.png"));
    let csv = out.join("data").join(format!("{name}.csv"));
    // (axis, value) -> trials
    let point = |t: &TrialData| -> Option<(String, f64)> {
        let case = t.point.get("case")?;
        let (axis, value) = case.split_once('_')?;
        Some((axis.to_string(), value.parse().ok()?))
    };
    let mut rows = Vec::new();
    let mut panels_data = Vec::new();
    for (axis, _, _) in AXES {
        let mut values: Vec<f64> = trials.iter().filter_map(point).filter(|p| p.0 == axis).map(|p| p.1).collect();
        values.sort_by(f64::total_cmp);
        values.dedup();
        let mut series = Vec::new();
        for (m, label, colour) in METHODS {
            let mut pts = Vec::new();
            for &v in &values {
                let per_trial: Vec<f64> =
                    trials.iter().filter(|t| point(t).is_some_and(|p| p.0 == axis && p.1 == v)).filter_map(|t| t.rmae(m)).collect();
                if let Some(r) = mean(&per_trial) {
                    pts.push((values.iter().position(|&u| u == v).unwrap_or(0), r));
                }
                rows.push(vec![axis.to_string(), v.to_string(), m.to_string(), per_trial.len().to_string(), fmt(mean(&per_trial))]);
            }
            series.push((label, colour, pts));
        }
        panels_data.push((values, series));
    }
    write_csv(&csv, &["axis", "value", "method", "trials", "rmae_pct_mean"], &rows)?;
    {
        let root = BitMapBackend::new(&png, (1400, 1000)).into_drawing_area();
        let err = plot_err(name);
        root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
        let (top, body) = root.split_vertically(40);
        legend(&top).map_err(&err)?;
        let panels = body.split_evenly((2, 2));
        for (i, (axis, title, x_label)) in AXES.iter().enumerate() {
            let (values, series) = &panels_data[i];
            if values.is_empty() {
                continue;
            }
            let names: Vec<String> = values.iter().map(|&v| if *axis == "lux" { level(v) } else { format!("{v}") }).collect();
            line_panel(&panels[i], title, x_label, "RMAE, mean over trials (%)", RMAE_FLOOR, &names, series).map_err(&err)?;
        }
        root.present().map_err(|e| err(e.to_string()))?;
    }
    let mut md = format!("## Fig. 15 — robustness\n\n![Fig. 15]({})\n\n{}\n\n", rel("figures", &png), provenance_summary(trials));
    md.push_str(
        "| panel | value | EventPro (CMax) RMAE (%) | Ev-Tach RMAE (%) | EEPPR RMAE (%) | trials |\n|---|---|---:|---:|---:|---:|\n",
    );
    for (i, (axis, title, _)) in AXES.iter().enumerate() {
        for v in &panels_data[i].0 {
            let x = panels_data[i].0.iter().position(|u| u == v).unwrap_or(0);
            let cell = |s: usize| panels_data[i].1[s].2.iter().find(|p| p.0 == x).map_or("—".to_string(), |p| format!("{:.3}", p.1));
            let n = trials.iter().filter(|t| point(t).is_some_and(|p| p.0 == *axis && p.1 == *v)).count();
            let label = if *axis == "lux" { format!("{} ({v} lux)", level(*v)) } else { format!("{v}") };
            md.push_str(&format!("| {title} | {label} | {} | {} | {} | {n} |\n", cell(0), cell(1), cell(2)));
        }
    }
    md.push_str(&format!("\n{PAPER}\n\nData behind the figure: [`{0}`]({0}).\n", rel("data", &csv)));
    Ok(FigureOutput { name: name.into(), png, csv, markdown: md })
}

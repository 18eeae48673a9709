//! Fig. 14 (paper section 5.2.2, overall performance): RMAE and latency distributions per
//! method, indoor testbed (a, b) and outdoor drone (c, d), from `fig14_overall` runs.
//! Latency here is each estimate's CPU time (`compute_us`): at `pace: max` the wall-clock
//! latency of a slow estimator is mostly its backlog, not its cost.

use std::path::Path;

use plotters::prelude::*;

use crate::data::{TrialData, fmt, mean, median, provenance_summary, write_csv};
use crate::plot::{METHODS, box_panel, legend, plot_err};
use crate::{FigureOutput, ReportError};

/// The paper's values (section 5.2.2), for the comparison column only.
const PAPER: [(&str, &str, &str, &str); 6] = [
    ("indoor", "cmax", "0.23", "3.14 ms"),
    ("indoor", "evtach", "0.48", "63.90 ms"),
    ("indoor", "eeppr", "6.19", "3.8 s"),
    ("outdoor", "cmax", "0.31", "3.22 ms"),
    ("outdoor", "evtach", "0.57 (derived: EventPro is 45.9 % lower)", "~3 orders of magnitude above EventPro"),
    ("outdoor", "eeppr", "14.8 (derived: EventPro is 97.9 % lower)", "~1 order of magnitude above EventPro"),
];

/// RMAE below this (%) is drawn at it (the log axis has no zero).
pub const RMAE_FLOOR: f64 = 0.001;

pub fn build(trials: &[TrialData], out: &Path) -> Result<FigureOutput, ReportError> {
    let name = "fig14_overall";
    let png = out.join("figures").join(format!("{name}.png"));
    let csv = out.join("data").join(format!("{name}.csv"));
    let cases = ["indoor", "outdoor"];
    let of_case = |c: &str| trials.iter().filter(|t| t.point.get("case").map(String::as_str) == Some(c)).collect::<Vec<_>>();

    let mut rows = Vec::new();
    for case in cases {
        for t in of_case(case) {
            for (m, _, _) in METHODS {
                let compute: Vec<f64> = t.estimates.iter().filter(|e| e.method == m).map(|e| e.compute_us).collect();
                let latency: Vec<f64> = t.estimates.iter().filter(|e| e.method == m).map(|e| e.latency_us).collect();
                rows.push(vec![
                    case.to_string(),
                    t.trial.clone(),
                    m.to_string(),
                    compute.len().to_string(),
                    fmt(t.rmae(m)),
                    fmt(median(&compute)),
                    fmt(median(&latency)),
                ]);
            }
        }
    }
    write_csv(&csv, &["case", "trial", "method", "estimates", "rmae_pct", "compute_p50_us", "latency_p50_us"], &rows)?;

    {
        let root = BitMapBackend::new(&png, (1400, 1040)).into_drawing_area();
        let err = plot_err(name);
        root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
        let (top, body) = root.split_vertically(40);
        legend(&top).map_err(&err)?;
        let panels = body.split_evenly((2, 2));
        for (i, case) in cases.iter().enumerate() {
            let ts = of_case(case);
            let rmae: Vec<(&str, RGBColor, Vec<f64>)> =
                METHODS.iter().map(|(m, label, c)| (*label, *c, ts.iter().filter_map(|t| t.rmae(m)).collect())).collect();
            let lat: Vec<(&str, RGBColor, Vec<f64>)> = METHODS
                .iter()
                .map(|(m, label, c)| {
                    (
                        *label,
                        *c,
                        ts.iter().flat_map(|t| t.estimates.iter().filter(|e| e.method == *m).map(|e| e.compute_us / 1e3)).collect(),
                    )
                })
                .collect();
            let (a, b) = (["a", "c"][i], ["b", "d"][i]);
            box_panel(&panels[2 * i], &format!("({a}) RMAE, {case} (n = {} trials)", ts.len()), "RMAE per trial (%)", RMAE_FLOOR, &rmae)
                .map_err(&err)?;
            box_panel(&panels[2 * i + 1], &format!("({b}) Latency, {case}"), "CPU time per estimate (ms)", 0.01, &lat).map_err(&err)?;
        }
        root.present().map_err(|e| err(e.to_string()))?;
    }

    let mut md = format!("## Fig. 14 — overall performance\n\n![Fig. 14]({})\n\n", rel("figures", &png));
    md.push_str(&format!("{}\n\n", provenance_summary(trials)));
    md.push_str("| case | method | trials | RMAE, mean over trials (%) | **paper** RMAE (%) | CPU per estimate, median (ms) | **paper** latency |\n");
    md.push_str("|---|---|---:|---:|---:|---:|---|\n");
    for case in cases {
        let ts = of_case(case);
        for (m, label, _) in METHODS {
            let per_trial: Vec<f64> = ts.iter().filter_map(|t| t.rmae(m)).collect();
            let compute: Vec<f64> =
                ts.iter().flat_map(|t| t.estimates.iter().filter(|e| e.method == m).map(|e| e.compute_us / 1e3)).collect();
            let paper = PAPER.iter().find(|p| p.0 == case && p.1 == m);
            md.push_str(&format!(
                "| {case} | {label} | {} | {} | {} | {} | {} |\n",
                per_trial.len(),
                mean(&per_trial).map_or("—".into(), |v| format!("{v:.3}")),
                paper.map_or("", |p| p.2),
                median(&compute).map_or("—".into(), |v| format!("{v:.3}")),
                paper.map_or("", |p| p.3),
            ));
        }
    }
    md.push_str(&format!(
        "\nData behind the figure: [`{}`]({}). Latency is each estimate's CPU time on one core \
         (`compute_us`); the paper reports end-to-end latency on an i7-12900K.\n",
        rel("data", &csv),
        rel("data", &csv)
    ));
    Ok(FigureOutput { name: name.into(), png, csv, markdown: md })
}

/// `dir/<file name>` for links relative to REPORT.md.
pub fn rel(dir: &str, p: &Path) -> String {
    format!("{dir}/{}", p.file_name().and_then(|f| f.to_str()).unwrap_or_default())
}

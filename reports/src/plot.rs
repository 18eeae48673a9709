//! Drawing: one colour per method across every figure, box plots and line plots on
//! log-scaled axes (the methods differ by orders of magnitude).

use plotters::coord::Shift;
use plotters::coord::combinators::LogCoord;
use plotters::prelude::*;

use crate::ReportError;

/// The estimators, in legend order: (`method` column value, label, colour).
pub const METHODS: [(&str, &str, RGBColor); 3] = [
    ("cmax", "EventPro (CMax)", RGBColor(31, 119, 180)),
    ("evtach", "Ev-Tach", RGBColor(255, 127, 14)),
    ("eeppr", "EEPPR", RGBColor(44, 160, 44)),
];

pub const FONT: &str = "sans-serif";

/// Registers a system TrueType font for text (plotters draws glyphs with ab_glyph).
pub fn register_font() -> Result<(), ReportError> {
    static DONE: std::sync::OnceLock<Result<(), String>> = std::sync::OnceLock::new();
    let candidates: Vec<String> = std::env::var("EVENTPRO_FONT")
        .into_iter()
        .chain(
            [
                "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
                "/usr/share/fonts/TTF/DejaVuSans.ttf",
                "/usr/share/fonts/dejavu/DejaVuSans.ttf",
                "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
                "/Library/Fonts/Arial.ttf",
                "C:\\Windows\\Fonts\\arial.ttf",
            ]
            .map(String::from),
        )
        .collect();
    let result = DONE.get_or_init(|| {
        for path in &candidates {
            if let Ok(bytes) = std::fs::read(path) {
                // Plotters keeps fonts for the process's lifetime.
                let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                if plotters::style::register_font(FONT, FontStyle::Normal, bytes).is_ok() {
                    return Ok(());
                }
            }
        }
        Err(candidates.join(", "))
    });
    result.clone().map_err(|looked| ReportError::NoFont { looked })
}

pub fn plot_err(figure: &str) -> impl Fn(String) -> ReportError + '_ {
    move |message| ReportError::Plot { figure: figure.to_string(), message }
}

/// Quartiles and whiskers (1.5 IQR, clamped to the data) of `v` (sorted inside).
pub fn box_stats(v: &[f64]) -> Option<[f64; 5]> {
    let mut v: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let q = |p: f64| {
        let i = p * (v.len() - 1) as f64;
        let (lo, hi) = (i.floor() as usize, i.ceil() as usize);
        v[lo] + (v[hi] - v[lo]) * (i - lo as f64)
    };
    let (q1, q2, q3) = (q(0.25), q(0.5), q(0.75));
    let iqr = q3 - q1;
    let lo = v.iter().copied().find(|&x| x >= q1 - 1.5 * iqr).unwrap_or(q1);
    let hi = v.iter().rev().copied().find(|&x| x <= q3 + 1.5 * iqr).unwrap_or(q3);
    Some([lo, q1, q2, q3, hi])
}

/// A positive log-axis range covering `values` down to `floor` (smaller values, exact zeros
/// among them, are drawn at the floor), in whole decades.
pub fn log_range(values: impl Iterator<Item = f64>, floor: f64) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
    for v in values.filter(|v| v.is_finite()) {
        let v = v.max(floor);
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (floor, floor * 10.0);
    }
    let lo = 10f64.powf(lo.log10().floor());
    let hi = 10f64.powf((hi.log10() + 0.05).ceil());
    (lo, if hi <= lo { lo * 10.0 } else { hi })
}

type LogChart<'a, 'b> = ChartContext<'a, BitMapBackend<'b>, Cartesian2d<plotters::coord::types::RangedCoordf64, LogCoord<f64>>>;

/// A titled chart with named, evenly spaced x positions and a log y axis from `lo` to `hi`,
/// its mesh and labels drawn.
fn categorical_log_chart<'a, 'b>(
    area: &'a DrawingArea<BitMapBackend<'b>, Shift>,
    title: &str,
    x_label: Option<&str>,
    y_label: &str,
    names: &[String],
    (lo, hi): (f64, f64),
) -> Result<LogChart<'a, 'b>, String> {
    let n = names.len();
    let mut chart = ChartBuilder::on(area)
        .caption(title, (FONT, 22))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d(-0.5f64..(n as f64 - 0.5), (lo..hi).log_scale())
        .map_err(|e| e.to_string())?;
    let label = |x: &f64| {
        let i = x.round();
        if (x - i).abs() < 1e-6 && i >= 0.0 { names.get(i as usize).cloned().unwrap_or_default() } else { String::new() }
    };
    let mut mesh = chart.configure_mesh();
    mesh.disable_x_mesh()
        .x_labels(n)
        .x_label_formatter(&label)
        .y_desc(y_label)
        .y_label_formatter(&|v| format_tick(*v))
        .label_style((FONT, 15))
        .axis_desc_style((FONT, 16));
    if let Some(x) = x_label {
        mesh.x_desc(x);
    }
    mesh.draw().map_err(|e| e.to_string())?;
    Ok(chart)
}

/// One panel of box plots, one box per group (method), on a log y axis. Values at or below
/// zero are drawn at the axis floor.
pub fn box_panel(
    area: &DrawingArea<BitMapBackend, Shift>,
    title: &str,
    y_label: &str,
    floor: f64,
    groups: &[(&str, RGBColor, Vec<f64>)],
) -> Result<(), String> {
    let (lo, hi) = log_range(groups.iter().flat_map(|g| g.2.iter().copied()), floor);
    let names: Vec<String> = groups.iter().map(|g| g.0.to_string()).collect();
    let mut chart = categorical_log_chart(area, title, None, y_label, &names, (lo, hi))?;
    for (i, (_, colour, values)) in groups.iter().enumerate() {
        let clamp = |v: f64| v.max(lo);
        let x = i as f64;
        if let Some([wl, q1, q2, q3, wh]) = box_stats(values) {
            let (l, r) = (x - 0.25, x + 0.25);
            chart.draw_series([Rectangle::new([(l, clamp(q1)), (r, clamp(q3))], colour.mix(0.35).filled())]).map_err(|e| e.to_string())?;
            chart.draw_series([Rectangle::new([(l, clamp(q1)), (r, clamp(q3))], colour.stroke_width(2))]).map_err(|e| e.to_string())?;
            for seg in [[(l, clamp(q2)), (r, clamp(q2))], [(x, clamp(wl)), (x, clamp(q1))], [(x, clamp(q3)), (x, clamp(wh))]] {
                chart.draw_series([PathElement::new(seg.to_vec(), colour.stroke_width(2))]).map_err(|e| e.to_string())?;
            }
            for w in [wl, wh] {
                chart
                    .draw_series([PathElement::new(vec![(x - 0.1, clamp(w)), (x + 0.1, clamp(w))], colour.stroke_width(2))])
                    .map_err(|e| e.to_string())?;
            }
        }
        // Every trial (or estimate) as a dot, spread sideways to stay visible.
        let n = values.len().max(1) as f64;
        chart
            .draw_series(values.iter().enumerate().filter(|(_, v)| v.is_finite()).map(|(k, &v)| {
                let dx = 0.36 * ((k as f64 + 0.5) / n - 0.5);
                Circle::new((x + dx, clamp(v)), 2, colour.mix(0.8).filled())
            }))
            .map_err(|e| e.to_string())?;
    }
    Ok(())
}

/// A method's line: label, colour, (x position, value) points.
pub type Series<'a> = (&'a str, RGBColor, Vec<(usize, f64)>);

/// One panel of lines, one per method: y (log, from `floor`) at the named x positions,
/// evenly spaced (categorical, as the paper's panels).
pub fn line_panel(
    area: &DrawingArea<BitMapBackend, Shift>,
    title: &str,
    x_label: &str,
    y_label: &str,
    floor: f64,
    x_names: &[String],
    series: &[Series],
) -> Result<(), String> {
    let (lo, hi) = log_range(series.iter().flat_map(|s| s.2.iter().map(|p| p.1)), floor);
    let mut chart = categorical_log_chart(area, title, Some(x_label), y_label, x_names, (lo, hi))?;
    for (_, colour, points) in series {
        let pts: Vec<(f64, f64)> = points.iter().filter(|p| p.1.is_finite()).map(|&(i, y)| (i as f64, y.max(lo))).collect();
        let c = *colour;
        chart.draw_series(LineSeries::new(pts.clone(), c.stroke_width(2))).map_err(|e| e.to_string())?;
        chart.draw_series(pts.iter().map(|&p| Circle::new(p, 5, c.filled()))).map_err(|e| e.to_string())?;
    }
    Ok(())
}

/// A legend strip naming every method's colour (for the box-plot figures).
pub fn legend(area: &DrawingArea<BitMapBackend, Shift>) -> Result<(), String> {
    let (w, _) = area.dim_in_pixel();
    let step = w as i32 / METHODS.len() as i32;
    for (i, (_, label, colour)) in METHODS.iter().enumerate() {
        let x = 40 + i as i32 * step;
        area.draw(&Rectangle::new([(x, 10), (x + 24, 26)], colour.filled())).map_err(|e| e.to_string())?;
        area.draw(&Text::new(label.to_string(), (x + 32, 8), (FONT, 18))).map_err(|e| e.to_string())?;
    }
    Ok(())
}

/// Tick text: decades as plain numbers (0.001, 1, 100), others to two significant digits.
fn format_tick(v: f64) -> String {
    let k = v.log10().round();
    if (v.log10() - k).abs() < 1e-6 {
        return if k >= 0.0 { format!("{}", 10f64.powi(k as i32)) } else { format!("{:.*}", (-k) as usize, 10f64.powi(k as i32)) };
    }
    let digits = (1 - v.log10().floor() as i32).max(0) as usize;
    format!("{v:.digits$}")
}

/// A chart on linear f64 axes.
pub type LinearChart<'a, 'b> =
    ChartContext<'a, BitMapBackend<'b>, Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>>;

/// A line of `points` with its legend entry.
pub fn labelled_line(chart: &mut LinearChart, points: Vec<(f64, f64)>, label: &str, colour: RGBColor) -> Result<(), String> {
    chart
        .draw_series(LineSeries::new(points, colour.stroke_width(2)))
        .map_err(|e| e.to_string())?
        .label(label)
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(3)));
    Ok(())
}

/// The legend box of the labelled series.
pub fn series_legend<'a, 'b: 'a>(chart: &mut LinearChart<'a, 'b>) -> Result<(), String> {
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font((FONT, 14))
        .draw()
        .map_err(|e| e.to_string())
}

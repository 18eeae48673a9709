//! Position error against a reference track (paper section 5.4). The paper's metric is the
//! "mean localization error ... the average positioning error across latitude, longitude, and
//! altitude": we read it as the mean over axes of the absolute error, `(|e_x| + |e_y| +
//! |e_z|) / 3`, and report the Euclidean error beside it.

use crate::fusion::Estimate;
use crate::series::interpolate;

/// The error of one estimate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PositionError {
    pub t_us: i64,
    pub error: [f64; 3],
    /// `(|e_x| + |e_y| + |e_z|) / 3`, m: the paper's metric.
    pub mean_axis_m: f64,
    pub euclidean_m: f64,
}

/// Errors of `estimates` against `reference` (sorted `(t_us, position)`, linear between
/// samples); estimates outside the reference's time span are skipped.
pub fn position_errors(estimates: &[Estimate], reference: &[(i64, [f64; 3])]) -> Vec<PositionError> {
    let (Some(first), Some(last)) = (reference.first(), reference.last()) else {
        return Vec::new();
    };
    estimates
        .iter()
        .filter(|e| e.t_us >= first.0 && e.t_us <= last.0)
        .filter_map(|e| {
            let r = interpolate(reference, e.t_us)?;
            let error = [e.position[0] - r[0], e.position[1] - r[1], e.position[2] - r[2]];
            Some(PositionError {
                t_us: e.t_us,
                error,
                mean_axis_m: error.iter().map(|v| v.abs()).sum::<f64>() / 3.0,
                euclidean_m: (error[0] * error[0] + error[1] * error[1] + error[2] * error[2]).sqrt(),
            })
        })
        .collect()
}

/// Summary of a set of errors.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct ErrorSummary {
    pub count: usize,
    pub mean_axis_m: f64,
    pub euclidean_mean_m: f64,
    pub mean_axis_p50_m: f64,
    pub mean_axis_p90_m: f64,
    /// Per-axis mean absolute error, m.
    pub axis_mean_abs_m: [f64; 3],
}

pub fn summarise(errors: &[PositionError]) -> ErrorSummary {
    let n = errors.len();
    let mean = |f: &dyn Fn(&PositionError) -> f64| if n == 0 { f64::NAN } else { errors.iter().map(f).sum::<f64>() / n as f64 };
    let mut sorted: Vec<f64> = errors.iter().map(|e| e.mean_axis_m).collect();
    sorted.sort_by(f64::total_cmp);
    let q = |p: f64| if n == 0 { f64::NAN } else { sorted[((p * (n - 1) as f64).round() as usize).min(n - 1)] };
    ErrorSummary {
        count: n,
        mean_axis_m: mean(&|e| e.mean_axis_m),
        euclidean_mean_m: mean(&|e| e.euclidean_m),
        mean_axis_p50_m: q(0.5),
        mean_axis_p90_m: q(0.9),
        axis_mean_abs_m: [mean(&|e| e.error[0].abs()), mean(&|e| e.error[1].abs()), mean(&|e| e.error[2].abs())],
    }
}

/// Empirical CDF `(value, fraction ≤ value)` of `values`.
pub fn cdf(values: &[f64]) -> Vec<(f64, f64)> {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    v.sort_by(f64::total_cmp);
    let n = v.len() as f64;
    v.iter().enumerate().map(|(i, &x)| (x, (i + 1) as f64 / n)).collect()
}

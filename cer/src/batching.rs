//! The adaptive batcher's arithmetic (paper section 3.3.1, with our rim-travel minimum):
//! how far a rotor's rim moves in a span, and the consistency rate λ of a candidate bundle.

/// The arc a rim point of radius `radius_px` travels in `span_us` at `omega` (rad/s), px:
/// what CMax resolves (a fraction of a pixel at the rim), so a batch's relative error is
/// about that fraction over this travel, whatever the disc size.
pub fn rim_travel_px(omega: Option<f64>, span_us: i64, radius_px: f64) -> f64 {
    omega.map_or(0.0, |w| w.abs() * span_us as f64 * 1e-6 * radius_px)
}

/// λ = |R(candidate) − R(last)| / R(last) of the paper's consistency test, `None` when the
/// last bundle's score is zero (nothing to compare against).
pub fn consistency_rate(last: f64, candidate: f64) -> Option<f64> {
    (last != 0.0).then(|| ((candidate - last) / last).abs())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rim_travel_is_angle_times_radius_and_zero_without_a_speed() {
        // 3000 RPM = 100π rad/s; 1 ms turns 0.1π rad; at 20 px that is 2π px.
        let w = 3000.0 * std::f64::consts::TAU / 60.0;
        assert!((rim_travel_px(Some(-w), 1000, 20.0) - std::f64::consts::TAU).abs() < 1e-9);
        assert_eq!(rim_travel_px(None, 1000, 20.0), 0.0);
    }

    #[test]
    fn consistency_rate_is_relative_and_undefined_after_nothing() {
        assert_eq!(consistency_rate(10.0, 13.0), Some(0.3));
        assert_eq!(consistency_rate(10.0, 7.0), Some(0.3));
        assert_eq!(consistency_rate(0.0, 7.0), None);
    }
}

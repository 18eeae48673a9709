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

/// The tracked speeds at the ends of recent batches, oldest first, and whether they are
/// steady: the batcher's cue for longer batches (`steady_max_bundles`, ours).
#[derive(Clone, Debug, Default)]
pub struct SpeedHistory {
    recent: std::collections::VecDeque<(i64, f64)>,
    steady: bool,
}

impl SpeedHistory {
    /// Records the tracked speed `omega` at batch end `t_us`: steady when the speeds over the
    /// last `window_us` (and one before, so the window is covered) stay within `tolerance`
    /// of it. Returns whether it is.
    pub fn note(&mut self, t_us: i64, omega: f64, window_us: i64, tolerance: f64) -> bool {
        self.recent.push_back((t_us, omega));
        while self.recent.len() > 2 && self.recent[1].0 <= t_us - window_us {
            self.recent.pop_front();
        }
        let covered = self.recent.front().is_some_and(|&(t, _)| t <= t_us - window_us);
        self.steady = covered && self.recent.iter().all(|&(_, w)| (w - omega).abs() <= tolerance * omega.abs());
        self.steady
    }

    /// Whether the speeds noted last were steady.
    pub fn is_steady(&self) -> bool {
        self.steady
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_speed_is_steady_once_the_window_is_covered_within_the_tolerance() {
        let mut h = SpeedHistory::default();
        // Batches every 4 ms at 1000 rad/s, a 20 ms window, 0.5 %.
        for (i, t) in (4_000..=16_000).step_by(4_000).enumerate() {
            assert!(!h.note(t, 1000.0 + i as f64, 20_000, 0.005), "{t}: the window is not covered yet");
        }
        h.note(20_000, 1001.0, 20_000, 0.005);
        assert!(h.note(24_000, 1002.0, 20_000, 0.005), "within 0.5 % over 20 ms");
        // A ripple: 1 % within the window is not steady, and stays so until it leaves it.
        assert!(!h.note(28_000, 1012.0, 20_000, 0.005));
        for t in (32_000..=44_000).step_by(4_000) {
            assert!(!h.note(t, 1012.0, 20_000, 0.005), "{t}: 1002 is still within the window");
        }
        assert!(h.note(52_000, 1012.0, 20_000, 0.005));
        assert!(h.is_steady());
        assert!(h.recent.len() <= 7, "memory is bounded by the window: {}", h.recent.len());
    }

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

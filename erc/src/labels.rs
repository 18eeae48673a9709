//! Motion labels for flights nobody labelled (real logs): from the vehicle's own track and
//! attitude, each sample gets one of the six basic motions, then runs of equal labels become
//! segments. Classes follow the six motions' order: hover 0, yaw 1, roll 2, pitch 3, climb 4,
//! descent 5.
//!
//! Rule (our choice; thresholds are fields): yaw when `|yaw rate| > yaw_dps`; else climb or
//! descent when `|v_up| > vertical_mps`; else pitch or roll when the horizontal speed exceeds
//! `horizontal_mps` (pitch when the body-forward component is the larger); else hover. Yaw
//! comes first because a turning drone's rotors split by spin whatever else it does.

use crate::Segment;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MotionThresholds {
    pub yaw_dps: f64,
    pub vertical_mps: f64,
    pub horizontal_mps: f64,
}

impl Default for MotionThresholds {
    fn default() -> Self {
        MotionThresholds { yaw_dps: 15.0, vertical_mps: 0.3, horizontal_mps: 1.0 }
    }
}

/// One sample of a track: vertical speed up, body-forward and body-left speeds (m/s), yaw
/// rate (deg/s, counter-clockwise from above).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrackSample {
    pub t_us: i64,
    pub up: f64,
    pub forward: f64,
    pub left: f64,
    pub yaw_rate_dps: f64,
}

pub fn label(s: &TrackSample, th: &MotionThresholds) -> usize {
    if s.yaw_rate_dps.abs() > th.yaw_dps {
        1
    } else if s.up > th.vertical_mps {
        4
    } else if s.up < -th.vertical_mps {
        5
    } else if s.forward.hypot(s.left) > th.horizontal_mps {
        if s.forward.abs() >= s.left.abs() { 3 } else { 2 }
    } else {
        0
    }
}

/// Runs of equal labels as segments: each from its first sample to the next run's first
/// sample (the last to its own last sample).
pub fn segments(track: &[TrackSample], th: &MotionThresholds) -> Vec<Segment> {
    let mut out: Vec<Segment> = Vec::new();
    for (i, s) in track.iter().enumerate() {
        let class = label(s, th);
        match out.last_mut() {
            Some(seg) if seg.class == class => seg.t_end_us = track.get(i + 1).map_or(s.t_us, |n| n.t_us),
            _ => {
                if let Some(seg) = out.last_mut() {
                    seg.t_end_us = s.t_us;
                }
                let end = track.get(i + 1).map_or(s.t_us, |n| n.t_us);
                out.push(Segment { id: out.len() as u32, t_start_us: s.t_us, t_end_us: end, class });
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn labels_follow_the_documented_rule_and_runs_become_segments() {
        let th = MotionThresholds::default();
        let at = |t, up, forward, left, yaw| TrackSample { t_us: t, up, forward, left, yaw_rate_dps: yaw };
        assert_eq!(label(&at(0, 1.0, 3.0, 0.0, 20.0), &th), 1, "yaw first");
        assert_eq!(label(&at(0, 0.5, 3.0, 0.0, 0.0), &th), 4);
        assert_eq!(label(&at(0, -0.5, 0.0, 0.0, 0.0), &th), 5);
        assert_eq!(label(&at(0, 0.0, -3.0, 1.0, 0.0), &th), 3);
        assert_eq!(label(&at(0, 0.0, 1.0, -3.0, 0.0), &th), 2);
        assert_eq!(label(&at(0, 0.1, 0.2, 0.2, 5.0), &th), 0);
        let track = [at(0, 0.0, 0.0, 0.0, 0.0), at(100, 0.0, 0.0, 0.0, 0.0), at(200, 1.0, 0.0, 0.0, 0.0), at(300, 1.0, 0.0, 0.0, 0.0)];
        let s = segments(&track, &th);
        assert_eq!(s.len(), 2);
        assert_eq!((s[0].class, s[0].t_start_us, s[0].t_end_us), (0, 0, 200));
        assert_eq!((s[1].class, s[1].t_start_us, s[1].t_end_us), (4, 200, 300));
    }
}

//! Labelled windows: each motion segment is cut into consecutive windows of `T_h` that lie
//! wholly inside it (a window straddling two motions has no single label).

/// A labelled stretch of flight.
#[derive(Clone, Debug, PartialEq)]
pub struct Segment {
    pub id: u32,
    pub t_start_us: i64,
    pub t_end_us: i64,
    /// Index into the caller's class names.
    pub class: usize,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LabelledWindow {
    pub segment: u32,
    pub t_end_us: i64,
    pub class: usize,
}

/// Windows of `window_us` every `hop_us` inside each segment, ending at
/// `t_start + window_us + k hop_us <= t_end`.
pub fn labelled_windows(segments: &[Segment], window_us: i64, hop_us: i64) -> Vec<LabelledWindow> {
    let mut out = Vec::new();
    for s in segments {
        let mut end = s.t_start_us + window_us;
        while end <= s.t_end_us {
            out.push(LabelledWindow { segment: s.id, t_end_us: end, class: s.class });
            end += hop_us.max(1);
        }
    }
    out
}

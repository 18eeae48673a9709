//! Labelled windows: each motion segment is cut into consecutive windows of `T_h` that lie
//! wholly inside it (a window straddling two motions has no single label).

/// Which stretch of each labelled segment is cut into windows.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Deserialize, serde::Serialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Span {
    /// The whole segment (`t_start_us`..`t_end_us`): acceleration, cruise, deceleration and
    /// the settling hover of a motion episode.
    #[default]
    Episode,
    /// Only where the motion holds its cruise speed (`steady_start_us`..`steady_end_us`, as
    /// `sim.flight` writes them): the paper does not say whether its samples include the
    /// transients, in which the end of a climb asks the rotors for what the start of a
    /// descent does.
    Steady,
}

impl Span {
    /// The motions table's start and end columns.
    pub fn columns(self) -> [&'static str; 2] {
        match self {
            Span::Episode => ["t_start_us", "t_end_us"],
            Span::Steady => ["steady_start_us", "steady_end_us"],
        }
    }

    pub fn parse(name: &str) -> Option<Span> {
        match name {
            "episode" => Some(Span::Episode),
            "steady" => Some(Span::Steady),
            _ => None,
        }
    }
}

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

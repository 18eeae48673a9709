//! A speed nominated for a batch: what the batcher's global scan hands the estimator.

/// A rotation speed a global scan of a batch nominated, and the half-width of the bracket
/// about it that a full-resolution pass searches (both rad/s, the speed signed). A plain
/// type here so that the batch message can carry it: the scan and the refinement are
/// `eventpro-cer`'s.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Nominee {
    pub omega: f64,
    pub bracket: f64,
}

//! Geometry-instructed event motion compensation (paper section 3.2).
//!
//! Each event of a propeller's batch is warped back to the reference time by rotating it
//! about the rotor centre by `-omega (t_k - t_ref)` (section 3.2.2, rotation about the T
//! axis only); the warped events are voted into an image `H`; the objective scores `H`; and
//! Brent's method finds the best `omega` (section 3.2.1c).
//!
//! Choices where the paper is silent, each a parameter:
//! - `t_ref` is the batch's middle (the optimum does not depend on it; a centred reference
//!   halves the largest warp and so the coarse-scan size). Callers stamp the estimate with
//!   the batch end.
//! - `r_acc = sum exp(h)` overflows for large batches: counts are divided by
//!   `count_scale` (default `max(1, N / 600)`, so `h <= 600` and `exp(h)` stays finite for
//!   every batch size). Empty pixels contribute in closed form, so only touched pixels cost.
//! - `epsilon` of `r_spa` defaults to 1 (an empty pixel then scores 1, any pixel with events
//!   less).
//! - The n-blade ambiguity and Brent's locality: with no prior, a coarse scan over the whole
//!   `[rpm_min, rpm_max]` (both spin directions when `direction` is auto) at a step that
//!   moves rim events by half a pixel picks the bracket (when the step count would exceed
//!   `max_scan`: first coarser — cells up to a sixth of the radius, then only the batch's
//!   middle in time, both voting nearest whatever `voting` says, as they only nominate —
//!   and at full resolution, with `voting`, within the best few coarse peaks). What a
//!   global scan nominated can be refined on another
//!   estimator's events of the same batch ([`estimate_from_nominees`]: the batcher's scan
//!   spares `cmax.rotation` its own);
//!   with `global_search: spectral` the peaks of the events' angular-temporal spectrum
//!   nominate in place of the coarse scans ([`crate::spectral`], ours);
//!   with a prior (the tracked previous estimate) the scan covers `prior * (1 +-
//!   track_window_min)`, widened to `track_window` when the best lies on its edge. Brent then
//!   refines within one step of the best scan point. Aliases at `omega + 2 pi k / (n T)`
//!   align only the batch's two ends, so they score below the true speed whenever events
//!   fill the batch in time.
//! - Oblique views (our extension of the paper's fronto-parallel model): callers pass events
//!   in the rectified frame of the rotor's ellipse ([`Coords::from_packet`] with a
//!   [`Disc`]), where the rotation is a rotation again.

use crate::brent;
use eventpro_events::Disc;
pub use eventpro_events::Nominee;
use eventpro_events::with_avx2;

/// What `H` is scored by (section 3.2.3; the last two for ablations).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize, schemars::JsonSchema), serde(rename_all = "snake_case"))]
pub enum Objective {
    /// `r_acc + r_spa`, the paper's objective.
    AccSpa,
    /// `sum exp(h)` alone.
    Acc,
    /// `sum 1 / (exp(h) - 1 + eps)` alone.
    Spa,
    /// Image variance, the classic contrast-maximisation objective.
    Variance,
    /// Sum of squares of `H`.
    SumOfSquares,
}

/// How a warped event votes into `H`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize, schemars::JsonSchema), serde(rename_all = "snake_case"))]
pub enum Voting {
    /// The nearest pixel takes the whole vote.
    Nearest,
    /// The four nearest pixels share it by distance (sub-pixel sensitivity).
    Bilinear,
}

/// How a search without a prior finds its candidate speeds over the whole range.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize, schemars::JsonSchema), serde(rename_all = "snake_case"))]
pub enum GlobalSearch {
    /// Coarse contrast scans of the whole range (both coarsenings), their best peaks refined.
    #[default]
    Scan,
    /// The peaks of the events' angular-temporal spectrum ([`crate::spectral`]), each
    /// refined by a full-resolution scan of its main lobe; the coarse scans when the
    /// spectrum shows no clear peak. Ours: it costs a fraction of the scans about a disc's
    /// centre, but about an axis off the events' centre (an orbiting object's, in the
    /// sensor's frame) the turn is not uniform in angle and its peaks mislead.
    Spectral,
}

/// The sign of the rotation: positive when atan2(y - cy, x - cx) grows with time in pixel
/// coordinates (rows down), i.e. clockwise as the image is shown.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize, schemars::JsonSchema), serde(rename_all = "snake_case"))]
pub enum Direction {
    /// Search both signs.
    #[default]
    Auto,
    /// Clockwise on screen (atan2 in pixel coordinates grows).
    Positive,
    /// Counter-clockwise on screen.
    Negative,
}

#[derive(Clone, Debug, PartialEq)]
pub struct CmaxParams {
    pub objective: Objective,
    pub voting: Voting,
    /// Gaussian blur of `H`, px (0: none).
    pub blur_px: f64,
    pub epsilon: f64,
    /// Divides counts before `exp`; `None`: `max(1, N / 600)`.
    pub count_scale: Option<f64>,
    pub rpm_min: f64,
    pub rpm_max: f64,
    pub direction: Direction,
    /// Relative half-width of the search around a prior.
    pub track_window: f64,
    /// The narrower window searched first around a prior; the full `track_window` follows
    /// only when the best speed lies on its edge.
    pub track_window_min: f64,
    /// Largest number of coarse-scan evaluations without a prior.
    pub max_scan: usize,
    /// The same around a prior: long batches need many half-pixel steps to cover
    /// `track_window`, so the scan runs on a coarser image and then on the full one within
    /// `tracked_bracket_steps` coarse steps of the best.
    pub max_tracked_scan: usize,
    /// Around a prior, the coarse scan's best is refined at full resolution within this many
    /// coarse steps of it: its bigger cells can rank the step next to the true peak's best,
    /// and within one step the refinement then climbed a side peak (4-5 blades on 22-49 px
    /// discs: one estimate in 5-16 off by 0.65-0.77 %, docs/decisions.md).
    pub tracked_bracket_steps: f64,
    /// Brent's tolerance, RPM.
    pub tol_rpm: f64,
    /// How a search without a prior nominates its candidates.
    pub global_search: GlobalSearch,
}

impl Default for CmaxParams {
    fn default() -> Self {
        CmaxParams {
            objective: Objective::AccSpa,
            voting: Voting::Nearest,
            blur_px: 0.0,
            epsilon: 1.0,
            count_scale: None,
            rpm_min: 500.0,
            rpm_max: 12_000.0,
            direction: Direction::Auto,
            track_window: 0.1,
            track_window_min: 0.02,
            max_scan: 400,
            max_tracked_scan: 8,
            tracked_bracket_steps: 2.0,
            tol_rpm: 0.1,
            global_search: GlobalSearch::Scan,
        }
    }
}

/// One propeller's events: coordinates (px) and times (s, relative to the reference).
#[derive(Clone, Copy, Debug)]
pub struct Batch<'a> {
    pub x: &'a [f32],
    pub y: &'a [f32],
    pub t_s: &'a [f32],
    pub cx: f64,
    pub cy: f64,
    /// Radius of the region voted into, px (the rotor disc).
    pub radius: f64,
}

impl Batch<'_> {
    pub fn len(&self) -> usize {
        self.x.len()
    }

    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// Largest |t - t_ref|, s.
    pub fn half_span(&self) -> f64 {
        self.t_s.iter().fold(0.0f32, |m, t| m.max(t.abs())) as f64
    }
}

/// The speed step (rad/s) that moves the rim of a disc of `radius` px by half a pixel over
/// `half_span` s: a scan's resolution.
pub(crate) fn half_pixel_step(radius: f64, half_span: f64) -> f64 {
    0.5 / (radius * half_span)
}

/// Event coordinates as CMax takes them: px as `f32`, times in seconds from a reference.
#[derive(Clone, Debug, Default)]
pub struct Coords {
    pub x: Vec<f32>,
    pub y: Vec<f32>,
    pub t_s: Vec<f32>,
}

impl Coords {
    /// Events `range` of a packet in the disc's rectified frame (where it is a circle),
    /// times relative to `t_ref_us`; with `clip`, only the events within the disc.
    pub fn from_packet(e: &eventpro_events::EventPacket, range: std::ops::Range<usize>, t_ref_us: i64, disc: &Disc, clip: bool) -> Coords {
        let mut c = Coords::default();
        c.fill(e, range, t_ref_us, disc, clip);
        c
    }

    /// [`Coords::from_packet`] into these buffers (kept, so that a caller scoring many
    /// spans allocates once).
    pub fn fill(&mut self, e: &eventpro_events::EventPacket, range: std::ops::Range<usize>, t_ref_us: i64, disc: &Disc, clip: bool) {
        let rectify = disc.rectifier();
        let seconds = |t: i64| ((t - t_ref_us) as f64 * 1e-6) as f32;
        let (ex, ey, et) = (&e.x[range.clone()], &e.y[range.clone()], &e.t[range]);
        if !clip {
            // Every event kept: column by column, in loops that vectorise.
            if rectify.is_identity() {
                self.x.clear();
                self.x.extend(ex.iter().map(|&x| x as f32));
                self.y.clear();
                self.y.extend(ey.iter().map(|&y| y as f32));
            } else {
                self.x.resize(ex.len(), 0.0);
                self.y.resize(ex.len(), 0.0);
                for (k, (&x, &y)) in ex.iter().zip(ey).enumerate() {
                    let (u, v) = rectify.apply(x as f64, y as f64);
                    (self.x[k], self.y[k]) = (u as f32, v as f32);
                }
            }
            self.t_s.clear();
            self.t_s.extend(et.iter().map(|&t| seconds(t)));
            return;
        }
        let r2 = disc.radius * disc.radius;
        self.x.clear();
        self.y.clear();
        self.t_s.clear();
        for ((&x, &y), &t) in ex.iter().zip(ey).zip(et) {
            let (x, y) = rectify.apply(x as f64, y as f64);
            if (x - disc.cx).powi(2) + (y - disc.cy).powi(2) > r2 {
                continue;
            }
            self.x.push(x as f32);
            self.y.push(y as f32);
            self.t_s.push(seconds(t));
        }
    }

    /// Keeps every `stride`-th event (the first, then each `stride` on).
    pub fn keep_every(&mut self, stride: usize) {
        if stride > 1 {
            for v in [&mut self.x, &mut self.y, &mut self.t_s] {
                *v = v.iter().step_by(stride).copied().collect();
            }
        }
    }

    /// These events as a batch about `like`'s centre and radius.
    fn batch_like<'a>(&'a self, like: &Batch) -> Batch<'a> {
        Batch { x: &self.x, y: &self.y, t_s: &self.t_s, ..*like }
    }

    /// The batch about `disc`'s centre (in its rectified frame).
    pub fn batch(&self, disc: &Disc) -> Batch<'_> {
        Batch { x: &self.x, y: &self.y, t_s: &self.t_s, cx: disc.cx, cy: disc.cy, radius: disc.radius }
    }
}

/// The image of warped events, reused across evaluations.
#[derive(Clone, Debug, Default)]
pub struct WarpImage {
    side: usize,
    cells: Vec<f32>,
    /// The first `touched_len` entries are the cells holding votes; the rest is scratch.
    touched: Vec<u32>,
    touched_len: usize,
    blurred: Vec<f32>,
    /// Per event: cos and sin of its warp angle at the speed being evaluated.
    cos: Vec<f64>,
    sin: Vec<f64>,
    /// Per event: the rotation step of a scan's next speed.
    step_cos: Vec<f64>,
    step_sin: Vec<f64>,
    /// Per event: where its warp votes.
    footprint: Footprint,
    /// `cell_score(c / scale)` for integer counts `c` below its length (nearest voting puts
    /// whole votes in cells), for the `(scale, epsilon, objective)` of `score_key`: filled
    /// up to the largest count met so far.
    score_table: Vec<f64>,
    score_key: Option<(u64, u64, Objective)>,
}

/// Per event: the cell its warp votes into (nearest voting), or the top-left cell of its
/// four and its offsets from that cell (bilinear voting); `side * side` when it falls outside.
#[derive(Clone, Debug, Default)]
struct Footprint {
    cell: Vec<u32>,
    frac_u: Vec<f32>,
    frac_v: Vec<f32>,
}

/// The widest image of warped events, cells a side.
const MAX_IMAGE_SIDE: usize = 1 << 15;

/// Integer cell counts whose score [`WarpImage::score_table`] can hold (higher ones are
/// computed each time).
const MAX_SCORE_TABLE_COUNTS: usize = 1 << 16;

impl WarpImage {
    /// Keeps the score table for this scale and objective (emptied when they change).
    fn prepare_scores(&mut self, scale: f64, p: &CmaxParams) {
        let key = (scale.to_bits(), p.epsilon.to_bits(), p.objective);
        if self.score_key != Some(key) {
            self.score_table.clear();
            self.score_key = Some(key);
        }
    }

    /// Clears the image for `side x side` cells and up to `votes` additions.
    fn reset(&mut self, side: usize, votes: usize) {
        // Zeroing the touched cells leaves the whole buffer zero, so a new side (coarse and
        // full-resolution scans alternate) only resizes it: no reallocation, no fresh pages.
        for &i in &self.touched[..self.touched_len] {
            self.cells[i as usize] = 0.0;
        }
        if self.side != side {
            self.side = side;
            self.cells.resize(side * side, 0.0);
        }
        self.touched_len = 0;
        if self.touched.len() < votes {
            self.touched.resize(votes, 0);
        }
    }

    fn touched(&self) -> &[u32] {
        &self.touched[..self.touched_len]
    }

    /// The image values (after the last evaluation), row-major, `side x side`.
    pub fn values(&self) -> (&[f32], usize) {
        (&self.cells, self.side)
    }
}

/// The objective at `omega` (rad/s, signed), voting into one-pixel cells.
pub fn objective(batch: &Batch, omega: f64, p: &CmaxParams, img: &mut WarpImage) -> f64 {
    objective_binned(batch, omega, p, 1.0, img)
}

fn objective_binned(batch: &Batch, omega: f64, p: &CmaxParams, bin: f64, img: &mut WarpImage) -> f64 {
    rotations(batch.t_s, omega, &mut img.cos, &mut img.sin);
    score_rotated(batch, p, bin, img)
}

/// The objective of the batch rotated by the angles in `img.cos` / `img.sin`.
fn score_rotated(batch: &Batch, p: &CmaxParams, bin: f64, img: &mut WarpImage) -> f64 {
    let half = batch.radius + 2.0;
    let side = ((2.0 * half) / bin).ceil() as usize + 1;
    // A disc no sensor has (or a radius that is not a number) scores nothing: the cell
    // indices are u32 and the warp's conversions assume an image side far below i32::MAX.
    if !half.is_finite() || side > MAX_IMAGE_SIDE {
        return f64::NEG_INFINITY;
    }
    // One spare slot: `add` writes before it knows whether the cell was new.
    img.reset(side, 4 * batch.len() + 1);
    let (ox, oy) = (batch.cx - half, batch.cy - half);
    let inv = 1.0 / bin;
    let lim = (side - 1) as f64;
    // Locals, not fields: the compiler cannot keep `img`'s vectors in registers across
    // stores into them. `add` is branch-free (whether a cell was empty is unpredictable):
    // it always writes the index and advances only for a cell's first positive vote.
    let WarpImage { cells, touched, touched_len, cos, sin, footprint, .. } = img;
    let (cells, touched, cos, sin) = (&mut cells[..], &mut touched[..], &cos[..], &sin[..]);
    let mut len = 0usize;
    let mut add = |i: usize, w: f32| {
        let c = &mut cells[i];
        let first = (*c == 0.0) & (w > 0.0);
        *c += w;
        touched[len] = i as u32;
        len += first as usize;
    };
    let (cx, cy) = (batch.cx, batch.cy);
    match p.voting {
        Voting::Nearest => {
            // Two passes: the warp of every event to its cell (branch-free, so it vectorises),
            // then the votes (a scatter). A warp off the image gets the index `side * side`,
            // which the votes skip.
            let outside = (side * side) as u32;
            let frame = CellFrame { cx, cy, ox, oy, inv, bound: lim + 1.0, side: side as u32 };
            nearest_cells(batch.x, batch.y, cos, sin, &frame, &mut footprint.cell);
            for &i in &footprint.cell {
                if i != outside {
                    add(i as usize, 1.0);
                }
            }
        }
        Voting::Bilinear => {
            // As for nearest voting: the warps in a vectorised pass, then the votes.
            let outside = (side * side) as u32;
            let frame = CellFrame { cx, cy, ox, oy, inv, bound: lim, side: side as u32 };
            bilinear_cells(batch.x, batch.y, cos, sin, &frame, footprint);
            let Footprint { cell, frac_u, frac_v } = &*footprint;
            for ((&i, &a), &b) in cell.iter().zip(frac_u).zip(frac_v) {
                if i != outside {
                    let i = i as usize;
                    add(i, (1.0 - a) * (1.0 - b));
                    add(i + 1, a * (1.0 - b));
                    add(i + side, (1.0 - a) * b);
                    add(i + side + 1, a * b);
                }
            }
        }
    }
    *touched_len = len;
    let scale = p.count_scale.unwrap_or_else(|| (batch.len() as f64 / 600.0).max(1.0));
    let cells = side * side;
    if p.blur_px > 0.0 {
        blur(img, p.blur_px / bin);
        let values = std::mem::take(&mut img.blurred);
        let score = score_all(&values, scale, p);
        img.blurred = values;
        return score;
    }
    let empty = (cells - img.touched().len()) as f64;
    let mut sum = 0.0;
    let mut sum_sq = 0.0;
    let squares = matches!(p.objective, Objective::Variance | Objective::SumOfSquares);
    if p.voting == Voting::Nearest && !squares {
        // Whole votes: each cell's score is a table lookup, not an exponential. The table
        // grows to a count when first met: a test of the count against its length, known
        // before the lookup, where a NaN test of the entry waited for it (a third of a
        // nearest evaluation's time went to that wait). The same scores, in the same order.
        img.prepare_scores(scale, p);
        let (table, cells) = (&mut img.score_table, &img.cells);
        for &i in &img.touched[..img.touched_len] {
            let count = cells[i as usize] as usize;
            if count >= table.len() && count < MAX_SCORE_TABLE_COUNTS {
                let scores = (table.len()..=count).map(|c| cell_score(c as f64 / scale, p));
                table.extend(scores);
            }
            sum += match table.get(count) {
                Some(&v) => v,
                None => cell_score(count as f64 / scale, p),
            };
        }
    } else if p.objective == Objective::AccSpa {
        sum = crate::score::acc_spa_sum(&img.cells, img.touched(), scale, p.epsilon);
    } else {
        for &i in img.touched() {
            let h = img.cells[i as usize] as f64;
            sum_sq += h * h;
            sum += cell_score(h / scale, p);
        }
    }
    match p.objective {
        Objective::AccSpa => sum + empty * (1.0 + 1.0 / p.epsilon),
        Objective::Acc => sum + empty,
        Objective::Spa => sum + empty / p.epsilon,
        Objective::Variance => {
            let total: f64 = img.touched().iter().map(|&i| img.cells[i as usize] as f64).sum();
            let mean = total / cells as f64;
            sum_sq / cells as f64 - mean * mean
        }
        Objective::SumOfSquares => sum_sq,
    }
}

/// Where warped events land: the rotor centre, the image's origin and cell size, and its side.
struct CellFrame {
    cx: f64,
    cy: f64,
    ox: f64,
    oy: f64,
    inv: f64,
    bound: f64,
    side: u32,
}

with_avx2! {
    /// Each event rotated by its `(cos, sin)` about the centre, as the index of its nearest cell
    /// (`side * side`, one past the image, when it falls outside). Runs with AVX2 where the CPU
    /// has it: the same operations in the same order (no fused multiply-add), so the same cells.
    fn nearest_cells(x: &[f32], y: &[f32], cos: &[f64], sin: &[f64], f: &CellFrame, out: &mut Vec<u32>) = nearest_cells_portable;
}

#[inline(always)]
fn nearest_cells_portable(x: &[f32], y: &[f32], cos: &[f64], sin: &[f64], f: &CellFrame, out: &mut Vec<u32>) {
    let outside = f.side * f.side;
    let n = x.len();
    out.resize(n, 0);
    // Equal lengths up front: no bounds checks in the loop, which then vectorises.
    let (y, cos, sin, cells) = (&y[..n], &cos[..n], &sin[..n], &mut out[..n]);
    for k in 0..n {
        let (dx, dy) = (x[k] as f64 - f.cx, y[k] as f64 - f.cy);
        let (c, s) = (cos[k], sin[k]);
        let u = (f.cx + dx * c - dy * s - f.ox) * f.inv + 0.5;
        let v = (f.cy + dx * s + dy * c - f.oy) * f.inv + 0.5;
        // Truncation is floor for the non-negative coordinates kept.
        let inside = (u >= 0.0) & (v >= 0.0) & (u < f.bound) & (v < f.bound);
        // Clamped first (a NaN becomes 0), so the conversions cannot overflow and need no
        // saturation code; where the event was outside, the cell is replaced anyway.
        let (u, v) = (u.max(0.0).min(f.bound), v.max(0.0).min(f.bound));
        // SAFETY: u and v are finite, in [0, bound], and bound (an image side, at most
        // MAX_IMAGE_SIDE: `score_rotated` checks) is far below i32::MAX.
        let (iu, iv) = unsafe { (u.to_int_unchecked::<i32>() as u32, v.to_int_unchecked::<i32>() as u32) };
        let i = iv.wrapping_mul(f.side).wrapping_add(iu);
        cells[k] = if inside { i } else { outside };
    }
}

with_avx2! {
    /// Each event rotated by its `(cos, sin)` about the centre, as its bilinear footprint: the
    /// top-left cell of the four it votes into (`side * side` when it falls outside) and its
    /// offsets in `[0, 1)` from that cell. AVX2 where the CPU has it (the same operations).
    fn bilinear_cells(x: &[f32], y: &[f32], cos: &[f64], sin: &[f64], f: &CellFrame, out: &mut Footprint) = bilinear_cells_portable;
}

#[inline(always)]
fn bilinear_cells_portable(x: &[f32], y: &[f32], cos: &[f64], sin: &[f64], f: &CellFrame, out: &mut Footprint) {
    let outside = f.side * f.side;
    let n = x.len();
    out.cell.resize(n, 0);
    out.frac_u.resize(n, 0.0);
    out.frac_v.resize(n, 0.0);
    let (y, cos, sin) = (&y[..n], &cos[..n], &sin[..n]);
    let (cells, frac_u, frac_v) = (&mut out.cell[..n], &mut out.frac_u[..n], &mut out.frac_v[..n]);
    for k in 0..n {
        let (dx, dy) = (x[k] as f64 - f.cx, y[k] as f64 - f.cy);
        let (c, s) = (cos[k], sin[k]);
        let u = (f.cx + dx * c - dy * s - f.ox) * f.inv;
        let v = (f.cy + dx * s + dy * c - f.oy) * f.inv;
        let inside = (u >= 0.0) & (v >= 0.0) & (u < f.bound) & (v < f.bound);
        // Clamped as in `nearest_cells_portable`; truncation is floor for these.
        let (u, v) = (u.max(0.0).min(f.bound), v.max(0.0).min(f.bound));
        // SAFETY: u and v are finite, in [0, bound], and bound (an image side, at most
        // MAX_IMAGE_SIDE: `score_rotated` checks) is far below i32::MAX.
        let (iu, iv) = unsafe { (u.to_int_unchecked::<i32>(), v.to_int_unchecked::<i32>()) };
        frac_u[k] = (u - iu as f64) as f32;
        frac_v[k] = (v - iv as f64) as f32;
        let i = (iv as u32).wrapping_mul(f.side).wrapping_add(iu as u32);
        cells[k] = if inside { i } else { outside };
    }
}

#[inline]
pub(crate) fn cell_score(h: f64, p: &CmaxParams) -> f64 {
    match p.objective {
        Objective::AccSpa => crate::score::acc_spa_of_exp(h.exp(), p.epsilon),
        Objective::Acc => h.exp(),
        Objective::Spa => 1.0 / (h.exp_m1() + p.epsilon),
        Objective::Variance | Objective::SumOfSquares => 0.0,
    }
}

fn score_all(values: &[f32], scale: f64, p: &CmaxParams) -> f64 {
    match p.objective {
        Objective::Variance => {
            let n = values.len() as f64;
            let mean = values.iter().map(|&v| v as f64).sum::<f64>() / n;
            values.iter().map(|&v| (v as f64 - mean).powi(2)).sum::<f64>() / n
        }
        Objective::SumOfSquares => values.iter().map(|&v| (v as f64).powi(2)).sum(),
        _ => values.iter().map(|&v| cell_score(v as f64 / scale, p)).sum(),
    }
}

/// Separable Gaussian blur of the cells into `img.blurred`.
fn blur(img: &mut WarpImage, sigma: f64) {
    let side = img.side;
    let r = (3.0 * sigma).ceil() as isize;
    let kernel: Vec<f32> = (-r..=r).map(|i| (-(i as f64).powi(2) / (2.0 * sigma * sigma)).exp() as f32).collect();
    let norm: f32 = kernel.iter().sum();
    let kernel: Vec<f32> = kernel.iter().map(|k| k / norm).collect();
    let mut rows = vec![0.0f32; side * side];
    blur_pass(&img.cells, &mut rows, side, &kernel, 1);
    img.blurred.clear();
    img.blurred.resize(side * side, 0.0);
    blur_pass(&rows, &mut img.blurred, side, &kernel, side);
}

/// One 1-D pass of a normalised kernel over a `side x side` image, along the axis whose
/// neighbours are `stride` cells apart (1: rows, `side`: columns); zero beyond the edges.
fn blur_pass(src: &[f32], dst: &mut [f32], side: usize, kernel: &[f32], stride: usize) {
    let r = (kernel.len() / 2) as isize;
    for y in 0..side {
        for x in 0..side {
            let along = if stride == 1 { x } else { y } as isize;
            let mut acc = 0.0;
            for (j, k) in kernel.iter().enumerate() {
                let p = along + j as isize - r;
                if p >= 0 && (p as usize) < side {
                    let (px, py) = if stride == 1 { (p as usize, y) } else { (x, p as usize) };
                    acc += k * src[py * side + px];
                }
            }
            dst[y * side + x] = acc;
        }
    }
}

/// The best speed for a batch.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Estimate {
    /// Signed angular speed, rad/s.
    pub omega: f64,
    pub rpm: f64,
    pub direction: i8,
    pub objective: f64,
    /// Objective evaluations spent.
    pub evaluations: u32,
}

const RPM: f64 = std::f64::consts::TAU / 60.0;

/// `(sin a, cos a)` to ~1e-11 absolute: reduction to `[-pi/4, pi/4]` by quarter turns,
/// then Taylor polynomials (to x^11 and x^12). Warps of a few hundred pixels need far less;
/// libm's `sin_cos` cost a third of each objective evaluation.
#[inline]
pub fn sin_cos(a: f64) -> (f64, f64) {
    use std::f64::consts::FRAC_PI_2;
    // Round half away from zero through an integer conversion: `f64::round` is a libm
    // call on x86-64 without SSE4.1 (3 % of a run's CPU in a profile of the hexacopter).
    let x = a * (1.0 / FRAC_PI_2);
    let q = (x + 0.5f64.copysign(x)) as i64 as f64;
    // Two-part pi/2 keeps the reduction exact enough for |a| up to ~1e6.
    let r = (a - q * FRAC_PI_2) - q * 6.123_233_995_736_766e-17;
    let r2 = r * r;
    let s = r * (1.0 + r2 * (-1.0 / 6.0 + r2 * (1.0 / 120.0 + r2 * (-1.0 / 5040.0 + r2 * (1.0 / 362_880.0 + r2 * (-1.0 / 39_916_800.0))))));
    let c = 1.0
        + r2 * (-0.5
            + r2 * (1.0 / 24.0 + r2 * (-1.0 / 720.0 + r2 * (1.0 / 40_320.0 + r2 * (-1.0 / 3_628_800.0 + r2 * (1.0 / 479_001_600.0))))));
    // The quarter turn by selects and sign flips, not a branch, so that loops of it
    // vectorise: q mod 4 = 0, 1, 2, 3 gives (s, c), (c, -s), (-s, -c), (-c, s).
    let q = q as i64;
    let odd = q & 1 != 0;
    let (sin, cos) = if odd { (c, s) } else { (s, c) };
    let sin = if q & 2 != 0 { -sin } else { sin };
    let cos = if q.wrapping_add(1) & 2 != 0 { -cos } else { cos };
    (sin, cos)
}

with_avx2! {
    /// `(cos, sin)` of `-omega * t` for each time `t` of `t_s` into `cos` and `sin`, with AVX2
    /// where the CPU has it (the same operations as [`sin_cos`], so the same values).
    fn rotations(t_s: &[f32], omega: f64, cos: &mut Vec<f64>, sin: &mut Vec<f64>) = rotations_portable;
}

#[inline(always)]
fn rotations_portable(t_s: &[f32], omega: f64, cos: &mut Vec<f64>, sin: &mut Vec<f64>) {
    cos.resize(t_s.len(), 0.0);
    sin.resize(t_s.len(), 0.0);
    let n = t_s.len();
    let (cos, sin) = (&mut cos[..n], &mut sin[..n]);
    for k in 0..n {
        (sin[k], cos[k]) = sin_cos(-omega * t_s[k] as f64);
    }
}

/// The best of an evenly spaced scan.
struct Scan {
    omega: f64,
    score: f64,
    /// Spacing of the scanned speeds.
    step: f64,
    /// Whether the best is the first or last speed scanned.
    at_edge: bool,
    /// The best local maxima of the scan, best first (at most [`REFINED_PEAKS`]).
    peaks: Vec<(f64, f64)>,
}

/// Local maxima of a coarse scan refined at full resolution: a coarse image can rank the
/// true peak second (its cells smear the sharp full-resolution optimum), so the best few are
/// refined and the best of those wins (with only the best refined, some first estimates
/// were off: docs/decisions.md).
const REFINED_PEAKS: usize = 3;

/// Events a global coarse scan runs on at most (an even subset).
const GLOBAL_COARSE_EVENTS: usize = 600;

/// Half-pixel steps either way: of a direct global scan's peak, the bracket it is nominated
/// with (a refinement on other events may find its best a step or two off); of a nominee's
/// best on the subset, the batch's scan ([`estimate_from_nominees`]).
const GLOBAL_REFINE_STEPS: usize = 2;

/// A coarse scan's cells are at most `radius / this`.
const MIN_COARSE_CELLS_PER_RADIUS: f64 = 6.0;

with_avx2! {
    /// Each event's rotation `(cos, sin)` turned on by its step `(step_cos, step_sin)`: one
    /// complex multiplication, with AVX2 where the CPU has it (the same operations, so the
    /// same values).
    fn advance(cos: &mut [f64], sin: &mut [f64], step_cos: &[f64], step_sin: &[f64]) = advance_portable;
}

#[inline(always)]
fn advance_portable(cos: &mut [f64], sin: &mut [f64], step_cos: &[f64], step_sin: &[f64]) {
    let n = cos.len();
    let (sin, step_cos, step_sin) = (&mut sin[..n], &step_cos[..n], &step_sin[..n]);
    for k in 0..n {
        let (c, s, cs, ss) = (cos[k], sin[k], step_cos[k], step_sin[k]);
        cos[k] = c * cs - s * ss;
        sin[k] = s * cs + c * ss;
    }
}

/// An even subset of at most [`GLOBAL_COARSE_EVENTS`] of the batch's events within
/// `keep` s of its reference time.
fn even_subset(batch: &Batch, keep: f64) -> Coords {
    let in_span: Vec<usize> = (0..batch.len()).filter(|&k| batch.t_s[k].abs() as f64 <= keep).collect();
    let stride = in_span.len().div_ceil(GLOBAL_COARSE_EVENTS).max(1);
    let mut sub = Coords::default();
    for &k in in_span.iter().step_by(stride) {
        sub.x.push(batch.x[k]);
        sub.y.push(batch.y[k]);
        sub.t_s.push(batch.t_s[k]);
    }
    sub
}

/// Scores `n` (at least 2) evenly spaced speeds from `a` to `b` on an image of `bin` px cells.
fn scan(batch: &Batch, p: &CmaxParams, a: f64, b: f64, n: usize, bin: f64, img: &mut WarpImage) -> Scan {
    let n = n.max(2);
    let dw = (b - a) / (n - 1) as f64;
    // Equally spaced speeds: each event's rotation advances by a fixed per-event step,
    // so the scan needs one complex multiplication per event and speed, not a sin_cos.
    rotations(batch.t_s, a, &mut img.cos, &mut img.sin);
    rotations(batch.t_s, dw, &mut img.step_cos, &mut img.step_sin);
    let mut best = Scan { omega: f64::NAN, score: f64::NEG_INFINITY, step: dw, at_edge: false, peaks: Vec::new() };
    let mut scores = Vec::with_capacity(n);
    for i in 0..n {
        if i > 0 {
            advance(&mut img.cos, &mut img.sin, &img.step_cos, &img.step_sin);
        }
        let r = score_rotated(batch, p, bin, img);
        scores.push(r);
        if r > best.score {
            best.omega = a + dw * i as f64;
            best.score = r;
            best.at_edge = i == 0 || i == n - 1;
        }
    }
    let at = |i: usize| scores.get(i).copied().unwrap_or(f64::NEG_INFINITY);
    let mut peaks: Vec<(f64, f64)> = (0..scores.len())
        .filter(|&i| at(i) >= at(i.wrapping_sub(1)) && at(i) > at(i + 1))
        .map(|i| (a + dw * i as f64, scores[i]))
        .collect();
    peaks.sort_by(|x, y| y.1.total_cmp(&x.1));
    peaks.truncate(REFINED_PEAKS);
    best.peaks = peaks;
    best
}

/// Finds the speed maximising the objective; `prior` is the tracked previous estimate
/// (rad/s, signed). `None` for an empty batch or one without time extent.
pub fn estimate(batch: &Batch, p: &CmaxParams, prior: Option<f64>, img: &mut WarpImage) -> Option<Estimate> {
    estimate_nominating(batch, p, prior, img, &mut Vec::new())
}

/// [`estimate`], with what a global scan nominated (the search without a prior, or when the
/// prior's windows gave nothing) left in `nominees`: the candidates its full-resolution
/// pass refined, or a direct scan's best peaks. Another estimator of the same batch can
/// refine them with its own events and objective ([`estimate_from_nominees`]) instead of
/// scanning the whole range again.
pub fn estimate_nominating(
    batch: &Batch,
    p: &CmaxParams,
    prior: Option<f64>,
    img: &mut WarpImage,
    nominees: &mut Vec<Nominee>,
) -> Option<Estimate> {
    nominees.clear();
    let mut refiner = Refiner::new(batch, p)?;
    let (half_span, step) = (refiner.half_span, refiner.step);
    let (lo, hi) = (p.rpm_min * RPM, p.rpm_max * RPM);
    let mut evaluations = 0u32;
    // Around a prior the window is narrow: one coarse scan on bigger cells, its best step
    // refined. A `global` scan (the whole speed range) is coarsened two ways — bigger cells
    // (at most a sixth of the radius: bigger ones leave a small disc a few cells wide and
    // its peak unresolved, 50 m, 6.5 px discs) and only the batch's middle in time — and the
    // best few peaks of both are refined: neither alone found the first speed of every rotor
    // at 10-50 m.
    // A global coarse scan only nominates peaks, which the full-resolution pass then scores
    // with `p`'s own voting: nearest votes (a table lookup per cell) nominate as well as
    // bilinear ones (four votes an event and an exp per cell) at a fraction of the cost.
    let mut search = |ranges: &[(f64, f64)], max_scan: usize, global: bool, img: &mut WarpImage, nominees: &mut Vec<Nominee>| {
        if global
            && p.global_search == GlobalSearch::Spectral
            && let Some(candidates) = spectral_candidates(batch, ranges)
        {
            let refined = refiner.refine(&candidates, false, img);
            evaluations += std::mem::take(&mut refiner.evaluations);
            // Handed on: each candidate's best on this batch, a few steps either way, where
            // its whole lobe (hundreds of steps on a large disc) was a first estimate's
            // largest cost.
            let bracket = SPECTRAL_HANDED_ON_STEPS * step;
            nominees.extend(refiner.batch_bests.iter().map(|&omega| Nominee { omega, bracket }));
            return refined;
        }
        let mut best = Scan { omega: f64::NAN, score: f64::NEG_INFINITY, step, at_edge: false, peaks: Vec::new() };
        let mut candidates = Vec::new();
        for &(a, b) in ranges {
            let n = ((b - a) / step).ceil() as usize + 1;
            if n <= max_scan {
                let s = scan(batch, p, a, b, n, 1.0, img);
                evaluations += n.max(2) as u32;
                if global {
                    nominees.extend(s.peaks.iter().map(|&(w, _)| Nominee { omega: w, bracket: GLOBAL_REFINE_STEPS as f64 * s.step }));
                }
                if s.score > best.score {
                    best = s;
                }
                continue;
            }
            let factor = (n as f64 / max_scan as f64).ceil();
            let cell_cap = (batch.radius / MIN_COARSE_CELLS_PER_RADIUS).floor().max(1.0);
            let variants: &[(f64, f64)] = if global { &[(cell_cap.min(factor), 1.0), (1.0, factor)] } else { &[(factor, 1.0)] };
            for &(bin, time_factor) in variants {
                // A global coarse scan only nominates peaks for the full-resolution pass, so
                // it runs on an even subset of at most `GLOBAL_COARSE_EVENTS` events.
                // Around a prior every event is scanned: no subset to build on this hot path.
                let s = if global {
                    let sub = even_subset(batch, half_span / time_factor);
                    scan(&sub.batch_like(batch), &refiner.nominating, a, b, max_scan, bin, img)
                } else {
                    scan(batch, p, a, b, max_scan, bin, img)
                };
                evaluations += max_scan as u32;
                best.at_edge |= s.score > best.score && s.at_edge;
                let (refined, bracket) = if global { (REFINED_PEAKS, s.step) } else { (1, p.tracked_bracket_steps * s.step) };
                candidates.extend(s.peaks.iter().take(refined).map(|&(w, _)| Nominee { omega: w, bracket }));
                if s.peaks.is_empty() && s.omega.is_finite() {
                    candidates.push(Nominee { omega: s.omega, bracket });
                }
            }
        }
        if global {
            nominees.extend_from_slice(&candidates);
        }
        let refined = refiner.refine(&candidates, false, img);
        evaluations += std::mem::take(&mut refiner.evaluations);
        if refined.score > best.score {
            best = Scan { at_edge: best.at_edge, ..refined };
        }
        best
    };
    let around = |w: f64, window: f64| {
        let (a, b) = ((w.abs() * (1.0 - window)).max(lo), (w.abs() * (1.0 + window)).min(hi));
        (a < b).then_some(if w > 0.0 { (a, b) } else { (-b, -a) })
    };
    let prior = prior.filter(|w| w.is_finite() && *w != 0.0);
    // Around a prior: the narrow window first, the full one when the best speed sits on the
    // narrow window's edge (the speed moved further than it allows).
    let mut best = None;
    if let Some(w) = prior {
        for window in [p.track_window_min.min(p.track_window), p.track_window] {
            if let Some(range) = around(w, window) {
                let s = search(&[range], p.max_tracked_scan, false, img, nominees);
                let done = !s.at_edge || window >= p.track_window;
                best = Some(s);
                if done {
                    break;
                }
            }
        }
    }
    let best = match best {
        Some(b) => b,
        None => search(&p.global_ranges(), p.max_scan, true, img, nominees),
    };
    polish(batch, p, best, evaluations, img)
}

/// Spectral peaks kept as a global search's candidates: the most prominent, and those at
/// least [`SPECTRAL_RUNNER_UP_SHARE`] of its prominence.
const SPECTRAL_CANDIDATES: usize = 3;

/// A spectral peak's prominence ([`crate::spectral::SpectralPeak::prominence`]) below which
/// the spectrum shows no rotor and the coarse scans search instead: random angles' highest
/// peaks reach about 8; on the randomized scenes and the drones at 10-50 m the batcher's
/// spectra put the rotor's speed first at 26 and more (docs/decisions.md, session 28).
const MIN_SPECTRAL_PROMINENCE: f64 = 15.0;

/// Runner-up peaks less prominent than this share of the first are not candidates.
const SPECTRAL_RUNNER_UP_SHARE: f64 = 0.25;

/// Half-width of a spectral candidate's bracket, in half main lobes of its harmonic: of the
/// speeds the coarse scans found where the first peak held them, 99 % lay within 0.7 half
/// lobes of it (a speed can move within a batch, and a lobe is wide).
const SPECTRAL_BRACKET_LOBES: f64 = 1.0;

/// Half-width of what a spectral search hands on for each candidate (its best speed on the
/// searched batch), in half-pixel steps: another estimator's events of the same batch put
/// the peak within a step or two of it.
const SPECTRAL_HANDED_ON_STEPS: f64 = 4.0;

/// The candidates [`GlobalSearch::Spectral`] refines, `None` when the spectrum shows no clear
/// peak within `ranges`.
fn spectral_candidates(batch: &Batch, ranges: &[(f64, f64)]) -> Option<Vec<Nominee>> {
    let peaks = crate::spectral::peaks(batch, ranges, 4 * SPECTRAL_CANDIDATES);
    let first = peaks.first().filter(|k| k.prominence >= MIN_SPECTRAL_PROMINENCE)?;
    let floor = SPECTRAL_RUNNER_UP_SHARE * first.prominence;
    let candidates = peaks
        .iter()
        .filter(|k| k.prominence >= floor)
        .take(SPECTRAL_CANDIDATES)
        .map(|k| {
            // Clipped to the range it lies in: the bracket's scan stays within rpm_range.
            let (lo, hi) = ranges.iter().copied().find(|&(a, b)| (a..=b).contains(&k.omega)).unwrap_or((k.omega, k.omega));
            let reach = SPECTRAL_BRACKET_LOBES * k.half_lobe;
            let (a, b) = ((k.omega - reach).max(lo), (k.omega + reach).min(hi));
            Nominee { omega: (a + b) / 2.0, bracket: (b - a) / 2.0 }
        })
        .collect();
    Some(candidates)
}

/// The speed maximising the objective of `batch` among `nominees` (another scan's of the
/// same batch, [`estimate_nominating`]; those outside `p`'s range and direction left out):
/// each bracket scanned at every step on the batch's even subset of 600 events with nearest
/// votes, and the best three of those on the batch, two steps either way of their subset's
/// best (scanning up to a dozen brackets on thousands of bilinear events would cost what
/// the global scan it replaces did). `None` when none is left, or as [`estimate`] is.
pub fn estimate_from_nominees(batch: &Batch, p: &CmaxParams, nominees: &[Nominee], img: &mut WarpImage) -> Option<Estimate> {
    let mut refiner = Refiner::new(batch, p)?;
    let ranges = p.global_ranges();
    let inside: Vec<Nominee> = nominees.iter().copied().filter(|n| ranges.iter().any(|&(a, b)| (a..=b).contains(&n.omega))).collect();
    if inside.is_empty() {
        return None;
    }
    // A batch no larger than the subset, voting as it does, is its own subset.
    let on_subset = batch.len() > GLOBAL_COARSE_EVENTS || p.voting != Voting::Nearest;
    let best = refiner.refine(&inside, on_subset, img);
    polish(batch, p, best, refiner.evaluations, img)
}

/// A batch's search: its half-pixel step, the nearest votes that nominate, and the
/// full-resolution pass over candidates' brackets.
struct Refiner<'a, 'b> {
    batch: &'a Batch<'b>,
    p: &'a CmaxParams,
    /// `p` with nearest votes: a scan that only nominates or locates.
    nominating: CmaxParams,
    /// A speed step that moves rim events by half a pixel.
    step: f64,
    half_span: f64,
    /// The batch's even subset nominees' brackets are first scanned on (built when first
    /// needed).
    subset: Option<Coords>,
    evaluations: u32,
    /// The best speed of each candidate scanned on the batch (not on the subset) by the
    /// last [`Refiner::refine`].
    batch_bests: Vec<f64>,
}

impl<'a, 'b> Refiner<'a, 'b> {
    /// `None` for an empty batch, one without time extent or without a radius.
    fn new(batch: &'a Batch<'b>, p: &'a CmaxParams) -> Option<Self> {
        let half_span = batch.half_span();
        if batch.is_empty() || half_span <= 0.0 || batch.radius <= 0.0 {
            return None;
        }
        let step = half_pixel_step(batch.radius, half_span);
        let nominating = CmaxParams { voting: Voting::Nearest, ..p.clone() };
        Some(Refiner { batch, p, nominating, step, half_span, subset: None, evaluations: 0, batch_bests: Vec::new() })
    }

    /// Each candidate's bracket scanned on the full-resolution batch; the best wins. Both
    /// coarse variants often nominate the same peak: it is scanned once. With `on_subset`,
    /// each bracket is first scanned on the subset (every step, nearest votes), and only the
    /// [`REFINED_PEAKS`] best of those on the batch, `GLOBAL_REFINE_STEPS` steps either way
    /// of their subset's best: up to a dozen candidates each scanned on thousands of
    /// bilinear events were most of a first estimate's CPU.
    fn refine(&mut self, candidates: &[Nominee], on_subset: bool, img: &mut WarpImage) -> Scan {
        let (batch, step) = (self.batch, self.step);
        let mut best = Scan { omega: f64::NAN, score: f64::NEG_INFINITY, step, at_edge: false, peaks: Vec::new() };
        let mut scanned: Vec<Nominee> = Vec::with_capacity(candidates.len());
        self.batch_bests.clear();
        // With `on_subset`: (subset score, speed) of each candidate's best on the subset.
        let mut located: Vec<(f64, f64)> = Vec::new();
        for &c in candidates {
            if scanned.iter().any(|v| (v.omega - c.omega).abs() <= v.bracket.min(c.bracket)) {
                continue;
            }
            scanned.push(c);
            let (a, b) = (c.omega - c.bracket, c.omega + c.bracket);
            let n = ((b - a) / step).ceil() as usize + 1;
            if on_subset {
                let half_span = self.half_span;
                let sub = self.subset.get_or_insert_with(|| even_subset(batch, half_span));
                let at = scan(&sub.batch_like(batch), &self.nominating, a, b, n, 1.0, img);
                self.evaluations += n.max(2) as u32;
                located.push((at.score, at.omega));
                continue;
            }
            let s = scan(batch, self.p, a, b, n, 1.0, img);
            self.evaluations += n.max(2) as u32;
            self.batch_bests.push(s.omega);
            if s.score > best.score {
                best = s;
            }
        }
        // Located on the subset at full resolution, the candidates are ranked there, and only
        // the best few scored on the batch.
        located.sort_by(|x, y| y.0.total_cmp(&x.0));
        let (reach, n) = (GLOBAL_REFINE_STEPS as f64 * step, 2 * GLOBAL_REFINE_STEPS + 1);
        for &(_, w) in located.iter().take(REFINED_PEAKS) {
            let s = scan(batch, self.p, w - reach, w + reach, n, 1.0, img);
            self.evaluations += n as u32;
            if s.score > best.score {
                best = s;
            }
        }
        best
    }
}

/// Brent's method within one step of a search's best, the estimate of the speed found.
fn polish(batch: &Batch, p: &CmaxParams, best: Scan, evaluations: u32, img: &mut WarpImage) -> Option<Estimate> {
    if !best.omega.is_finite() {
        return None;
    }
    let (w0, dw) = (best.omega, best.step);
    // The image left behind is Brent's last evaluation's, not necessarily the chosen speed's:
    // a caller that shows an image evaluates its speed itself.
    let (w, r, n) = brent::maximise(|w| objective(batch, w, p, img), w0 - dw, w0 + dw, w0, p.tol_rpm * RPM, 100);
    Some(Estimate { omega: w, rpm: w.abs() / RPM, direction: if w >= 0.0 { 1 } else { -1 }, objective: r, evaluations: evaluations + n })
}

impl CmaxParams {
    /// The speed ranges a global scan covers (rad/s, signed): `rpm_min..rpm_max` in the
    /// directions `direction` allows.
    fn global_ranges(&self) -> Vec<(f64, f64)> {
        let (lo, hi) = (self.rpm_min * RPM, self.rpm_max * RPM);
        let mut ranges = Vec::new();
        if self.direction != Direction::Negative {
            ranges.push((lo, hi));
        }
        if self.direction != Direction::Positive {
            ranges.push((-hi, -lo));
        }
        ranges
    }
}

/// [`estimate`], then the n-blade aliases of the batch's span checked explicitly: an
/// `blades`-fold pattern looks the same after turning by 2π/n, so over a batch of span T the
/// speeds ω ± 2π/(n T) line the blades up at both ends as well as ω does, and a search
/// started near one of them (a prior from a wrong first estimate) may stay there. Each alias
/// of the same sign inside `rpm_min..rpm_max` costs one evaluation, and a full search only
/// when it scores above the estimate; the better estimate is kept.
pub fn estimate_checking_aliases(batch: &Batch, p: &CmaxParams, prior: Option<f64>, blades: u32, img: &mut WarpImage) -> Option<Estimate> {
    estimate_checking_aliases_from(batch, p, prior, &[], blades, img)
}

/// [`estimate_checking_aliases`]; without a prior, the speeds another scan of the batch
/// nominated (`nominees`, when any lies in range) are refined instead of a global scan.
pub fn estimate_checking_aliases_from(
    batch: &Batch,
    p: &CmaxParams,
    prior: Option<f64>,
    nominees: &[Nominee],
    blades: u32,
    img: &mut WarpImage,
) -> Option<Estimate> {
    let nominated = match prior {
        None if !nominees.is_empty() => estimate_from_nominees(batch, p, nominees, img),
        _ => None,
    };
    let mut e = match nominated {
        Some(e) => e,
        None => estimate(batch, p, prior, img)?,
    };
    let span = 2.0 * batch.half_span();
    if span <= 0.0 || blades == 0 {
        return Some(e);
    }
    for k in [-1.0, 1.0] {
        let alias = e.omega + k * std::f64::consts::TAU / (blades as f64 * span);
        let rpm = alias.abs() / RPM;
        let in_range = rpm >= p.rpm_min && rpm <= p.rpm_max && alias.signum() == e.omega.signum();
        if in_range
            && objective(batch, alias, p, img) > e.objective
            && let Some(a) = estimate(batch, p, Some(alias), img)
            && a.objective > e.objective
        {
            e = a;
        }
    }
    Some(e)
}

/// An estimate checked against another start: its batch searched again about `prior` (a
/// later batch's speed; `None`: a global scan), the better of the two by this batch's
/// objective. A first estimate has no tracked speed to trust: a global scan's coarse images
/// can rank a neighbouring peak first, and a coarse prior can hold a narrow search far off.
pub fn rechecked(batch: &Batch, e: Estimate, prior: Option<f64>, p: &CmaxParams, blades: u32, img: &mut WarpImage) -> Estimate {
    rechecked_from(batch, e, prior, &[], p, blades, img)
}

/// [`rechecked`] without a prior, `nominees` (another global scan's, when any lies in
/// range) refined instead of a global scan.
pub fn rechecked_among(batch: &Batch, e: Estimate, nominees: &[Nominee], p: &CmaxParams, blades: u32, img: &mut WarpImage) -> Estimate {
    rechecked_from(batch, e, None, nominees, p, blades, img)
}

fn rechecked_from(
    batch: &Batch,
    e: Estimate,
    prior: Option<f64>,
    nominees: &[Nominee],
    p: &CmaxParams,
    blades: u32,
    img: &mut WarpImage,
) -> Estimate {
    match estimate_checking_aliases_from(batch, p, prior, nominees, blades, img) {
        Some(again) if again.objective > e.objective => again,
        _ => e,
    }
}

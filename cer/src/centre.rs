//! The rotation centre of an object that is not a filled symmetric disc (a marker on a disc,
//! a one-bladed rotor, an off-centre spot), where CMax (section 3.2) cannot take the events'
//! centroid as the axis: the paper's propellers are symmetric, so it never has to say.
//!
//! Our method: cut each batch into time slices; each slice's event centroid is where the
//! object was. An off-centre object's centroids move on a circle about the axis, and a
//! least-squares circle through them (Kåsa's algebraic fit) gives the centre. A symmetric
//! rotor's centroids all sit on its hub, so their spread is small and their mean is the
//! centre: the same function serves both, without being told which it sees. A batch may hold
//! only a short arc (a few degrees of a slow marker), through which a circle is poorly
//! determined, so a caller keeps the centroids of successive batches (the axis stays put) and
//! reports how much of a turn they cover. Seen obliquely the orbit is an ellipse: once the
//! centroids cover most of a turn, a conic through them gives its centre and shape, and the
//! caller warps where it is a circle again.

/// A fitted rotation centre (in the coordinates the events were given in).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CentreFit {
    pub cx: f64,
    pub cy: f64,
    /// Radius of the circle the slice centroids move on (0 when they did not move).
    pub orbit_px: f64,
    /// The angle the centroids cover about the centre, rad (0 when they did not move): a
    /// circle through a short arc is poorly determined.
    pub arc_rad: f64,
    /// The farthest event from the centre: a disc of this radius holds every event.
    pub reach_px: f64,
    /// The orbit's shape: an oblique view turns a circular orbit into an ellipse of this
    /// minor/major ratio (1: a circle, also whenever the arc is too short to tell), its major
    /// axis at `major_angle_rad`. Warping an orbit in the sensor's frame with a uniform
    /// rotation would be off by up to a factor of the ratio through each turn.
    pub axis_ratio: f64,
    pub major_angle_rad: f64,
}

/// The event centroids of `slices` equal time slices of time-sorted events (`x`, `y`, `t_s`);
/// slices with fewer than 3 events have none.
pub fn slice_centroids(x: &[f32], y: &[f32], t_s: &[f32], slices: usize) -> Vec<(f64, f64)> {
    let n = x.len().min(y.len()).min(t_s.len());
    if n == 0 || slices == 0 {
        return Vec::new();
    }
    let (t0, t1) = (t_s[0] as f64, t_s[n - 1] as f64);
    let span = (t1 - t0).max(f64::MIN_POSITIVE);
    let mut sums = vec![(0.0f64, 0.0f64, 0usize); slices];
    for k in 0..n {
        let s = (((t_s[k] as f64 - t0) / span * slices as f64) as usize).min(slices - 1);
        sums[s].0 += x[k] as f64;
        sums[s].1 += y[k] as f64;
        sums[s].2 += 1;
    }
    sums.iter().filter(|s| s.2 >= 3).map(|s| (s.0 / s.2 as f64, s.1 / s.2 as f64)).collect()
}

/// The axis the centroid `points` turn about: their mean when they spread less than
/// `min_orbit_px` (RMS distance from the mean), else their least-squares circle; points that
/// moved along a line give an infinite orbit and no arc (the axis is not determined yet).
/// `reach_px` is left 0 (it depends on the events). `None` for fewer than 3 points.
pub fn fit_axis(points: &[(f64, f64)], min_orbit_px: f64, ellipse: bool) -> Option<CentreFit> {
    if points.len() < 3 {
        return None;
    }
    let m = points.len() as f64;
    let (mx, my) = (points.iter().map(|p| p.0).sum::<f64>() / m, points.iter().map(|p| p.1).sum::<f64>() / m);
    let spread = (points.iter().map(|p| (p.0 - mx).powi(2) + (p.1 - my).powi(2)).sum::<f64>() / m).sqrt();
    let still = CentreFit { cx: mx, cy: my, orbit_px: 0.0, arc_rad: 0.0, reach_px: 0.0, axis_ratio: 1.0, major_angle_rad: 0.0 };
    if spread < min_orbit_px {
        return Some(still);
    }
    let Some((cx, cy, orbit)) = kasa(points, mx, my) else { return Some(CentreFit { orbit_px: f64::INFINITY, ..still }) };
    let circle = CentreFit { cx, cy, orbit_px: orbit, arc_rad: arc_covered(points, cx, cy), ..still };
    if !ellipse || circle.arc_rad < ELLIPSE_MIN_ARC_RAD || points.len() < ELLIPSE_MIN_POINTS {
        return Some(circle);
    }
    // Most of a turn: the orbit's ellipse (an oblique view), about its own centre.
    match fit_ellipse(points, mx, my) {
        Some(e) if e.axis_ratio > MIN_AXIS_RATIO && e.axis_ratio < ROUND_AXIS_RATIO => Some(CentreFit {
            cx: e.cx,
            cy: e.cy,
            orbit_px: e.major_px,
            axis_ratio: e.axis_ratio,
            major_angle_rad: e.major_angle_rad,
            ..circle
        }),
        _ => Some(circle),
    }
}

/// The arc of their orbit the centroids must cover before its ellipse is fitted (an ellipse
/// through a short arc is poorly determined), and the fewest centroids.
const ELLIPSE_MIN_ARC_RAD: f64 = 1.5 * std::f64::consts::PI;
const ELLIPSE_MIN_POINTS: usize = 12;
/// Flatter fitted orbits are taken for a failed fit (a view beyond 80°).
const MIN_AXIS_RATIO: f64 = 0.17;
/// Rounder fitted orbits stay circles: near a frontal view the fitted ratio is mostly the
/// centroids' noise, and rectifying by it warped worse than not (docs/decisions.md).
const ROUND_AXIS_RATIO: f64 = 0.95;

/// An ellipse fitted to points.
#[derive(Clone, Copy, Debug)]
struct Ellipse {
    cx: f64,
    cy: f64,
    major_px: f64,
    axis_ratio: f64,
    major_angle_rad: f64,
}

/// The least-squares conic `A u² + B uv + C v² + D u + E v + F = 0` with `A + C = 1` through
/// centred points (`u = x - mx`, `v = y - my`), when it is an ellipse: its centre, semi-major
/// axis, minor/major ratio and major-axis angle. `None` for a singular system or another conic.
fn fit_ellipse(points: &[(f64, f64)], mx: f64, my: f64) -> Option<Ellipse> {
    // With A = 1 - C the conic is linear in (C, B, D, E, F): rows [v² - u², uv, u, v, 1], target -u².
    let mut m = [[0.0f64; 6]; 5];
    for &(x, y) in points {
        let (u, v) = (x - mx, y - my);
        let row = [v * v - u * u, u * v, u, v, 1.0];
        for i in 0..5 {
            for j in 0..5 {
                m[i][j] += row[i] * row[j];
            }
            m[i][5] -= row[i] * u * u;
        }
    }
    let [c, b, d, e, f] = solve5(m)?;
    let a = 1.0 - c;
    // An ellipse: 4AC - B² > 0.
    let disc = 4.0 * a * c - b * b;
    if disc <= 0.0 {
        return None;
    }
    let (uc, vc) = ((b * e - 2.0 * c * d) / disc, (b * d - 2.0 * a * e) / disc);
    // The conic about its centre: A u² + B uv + C v² = -F' with F' the value at the centre.
    let f0 = a * uc * uc + b * uc * vc + c * vc * vc + d * uc + e * vc + f;
    let mean = (a + c) / 2.0;
    let half = (((a - c) / 2.0).powi(2) + (b / 2.0).powi(2)).sqrt();
    let (small, large) = (mean - half, mean + half);
    if small <= 0.0 || -f0 <= 0.0 {
        return None;
    }
    // The major axis lies along the smaller eigenvalue's eigenvector of [[A, B/2], [B/2, C]].
    let major_angle_rad = 0.5 * b.atan2(a - c) + std::f64::consts::FRAC_PI_2;
    Some(Ellipse { cx: mx + uc, cy: my + vc, major_px: (-f0 / small).sqrt(), axis_ratio: (small / large).sqrt(), major_angle_rad })
}

/// Gaussian elimination with partial pivoting of a 5x5 system (augmented column 5).
fn solve5(mut m: [[f64; 6]; 5]) -> Option<[f64; 5]> {
    let scale = (0..5).map(|i| m[i][i].abs()).fold(0.0, f64::max).max(f64::MIN_POSITIVE);
    for col in 0..5 {
        let pivot = (col..5).max_by(|&i, &j| m[i][col].abs().total_cmp(&m[j][col].abs()))?;
        if m[pivot][col].abs() < 1e-12 * scale {
            return None;
        }
        m.swap(col, pivot);
        let pivot_row = m[col];
        for row in m.iter_mut().skip(col + 1) {
            let k = row[col] / pivot_row[col];
            for (x, p) in row[col..].iter_mut().zip(&pivot_row[col..]) {
                *x -= k * p;
            }
        }
    }
    let mut x = [0.0; 5];
    for i in (0..5).rev() {
        let rest: f64 = (i + 1..5).map(|j| m[i][j] * x[j]).sum();
        x[i] = (m[i][5] - rest) / m[i][i];
    }
    Some(x)
}

/// The angle `points` cover about (cx, cy): a full turn less the largest empty gap.
fn arc_covered(points: &[(f64, f64)], cx: f64, cy: f64) -> f64 {
    let mut angles: Vec<f64> = points.iter().map(|p| (p.1 - cy).atan2(p.0 - cx)).collect();
    angles.sort_by(f64::total_cmp);
    let wrap = angles[0] + std::f64::consts::TAU - angles[angles.len() - 1];
    let gap = angles.windows(2).map(|w| w[1] - w[0]).fold(wrap, f64::max);
    std::f64::consts::TAU - gap
}

/// What an [`OrbitTracker`] knows of the axis after a batch.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum AxisState {
    /// The centroids sit still (a hub) or cover enough of their orbit; `reach_px` is the
    /// batch's.
    Known(CentreFit),
    /// They move but cover too short an arc for their circle to be trusted.
    Undetermined(CentreFit),
    /// Too few centroids yet.
    NoData,
}

/// One object's axis over successive batches: the slice centroids of its recent batches
/// (the axis stays put while the object turns), fitted after each batch.
#[derive(Clone, Debug)]
pub struct OrbitTracker {
    slices: usize,
    capacity: usize,
    min_arc_rad: f64,
    /// Whether most of a turn's centroids get their ellipse fitted (else always a circle).
    ellipse: bool,
    points: std::collections::VecDeque<(f64, f64)>,
}

impl OrbitTracker {
    /// `slices` per batch, at most `capacity` centroids kept, and the arc
    /// (rad) they must cover before a moving axis counts as known; an orbit's ellipse is
    /// fitted once they cover most of a turn.
    pub fn new(slices: usize, capacity: usize, min_arc_rad: f64) -> OrbitTracker {
        OrbitTracker { slices, capacity, min_arc_rad, ellipse: true, points: Default::default() }
    }

    /// Circles only, however much of the orbit the centroids cover.
    pub fn circles_only(self) -> OrbitTracker {
        OrbitTracker { ellipse: false, ..self }
    }

    /// Adds a batch of time-sorted events and fits the axis ([`fit_axis`], `min_orbit_px`)
    /// to its centroids and the earlier ones.
    pub fn update(&mut self, x: &[f32], y: &[f32], t_s: &[f32], min_orbit_px: f64) -> AxisState {
        self.points.extend(slice_centroids(x, y, t_s, self.slices));
        while self.points.len() > self.capacity {
            self.points.pop_front();
        }
        let Some(mut fit) = fit_axis(self.points.make_contiguous(), min_orbit_px, self.ellipse) else { return AxisState::NoData };
        fit.reach_px = reach(x, y, fit.cx, fit.cy);
        if fit.orbit_px > 0.0 && fit.arc_rad < self.min_arc_rad { AxisState::Undetermined(fit) } else { AxisState::Known(fit) }
    }
}

/// How [`search_axis`] looks for a hub.
#[derive(Clone, Copy, Debug)]
pub struct AxisSearch {
    /// Candidates lie within this distance of the seed, px (a square).
    pub half_width_px: f64,
    /// Spacing of the coarse grid, px; a pattern search (the 8 neighbours at half the
    /// spacing, down to 1 px) refines its best.
    pub coarse_step_px: f64,
    /// Events per batch the coarse grid and the refinement warp (even subsets): the coarse
    /// grid only has to land near the hub.
    pub coarse_events: usize,
    pub fine_events: usize,
    /// The speed (rad/s) each candidate's batches are searched about, instead of the whole
    /// range: a local refinement, where the speed is already known about a nearby centre,
    /// costs each candidate a tracked estimate rather than a global scan. Its pattern search
    /// then also stays within `half_width_px` of the seed.
    pub prior_omega: Option<f64>,
}

/// The centre about which `batches` (time-sorted events of one object, sensor frame, each
/// batch's times about its own reference) warp sharpest: the sum over the batches of the
/// best CMax objective about the centre, each batch searched over the speed range, on a
/// grid about `seed` (coarse, then 1 px about its best). For a hub the events do not centre
/// on: a wheel seen partly, a rotor the segmentation cuts. Every candidate warps the same
/// events into the same image (radius `reach_px` + the half width about the seed), so their
/// objectives compare. `None` without a batch that has events.
pub fn search_axis(
    batches: &[crate::Coords],
    seed: (f64, f64),
    reach_px: f64,
    s: &AxisSearch,
    p: &crate::CmaxParams,
    img: &mut crate::WarpImage,
) -> Option<(f64, f64)> {
    let subsets = |events: usize| -> Vec<crate::Coords> {
        batches
            .iter()
            .filter(|b| b.x.len() >= 3)
            .map(|b| {
                let mut c = b.clone();
                c.keep_every(b.x.len().div_ceil(events.max(1)));
                c
            })
            .collect()
    };
    let (coarse_set, fine_set) = (subsets(s.coarse_events), subsets(s.fine_events));
    if coarse_set.is_empty() {
        return None;
    }
    let radius = reach_px + s.half_width_px * std::f64::consts::SQRT_2;
    // The sum of squared counts (the classical CMax variance, the image fixed): r_acc's
    // exponential rewards a few peaky cells, which a wrong centre with a wrong speed can
    // pile up (a cropped bar: 45 % above the hub's score, 3 px off).
    let p = crate::CmaxParams { objective: crate::Objective::SumOfSquares, ..p.clone() };
    let step = s.coarse_step_px.max(1.0);
    let n = (s.half_width_px / step).floor() as i64;
    let mut best = (f64::NEG_INFINITY, seed);
    for i in -n..=n {
        for j in -n..=n {
            let c = (seed.0 + i as f64 * step, seed.1 + j as f64 * step);
            let score = axis_score(&coarse_set, c.0, c.1, radius, &p, s.prior_omega, img);
            if score > best.0 {
                best = (score, c);
            }
        }
    }
    let mut centre = best.1;
    let mut best_score = axis_score(&fine_set, centre.0, centre.1, radius, &p, s.prior_omega, img);
    let mut step = step / 2.0;
    while step >= 0.5 {
        let mut moved = false;
        for (di, dj) in [(-1.0, -1.0), (-1.0, 0.0), (-1.0, 1.0), (0.0, -1.0), (0.0, 1.0), (1.0, -1.0), (1.0, 0.0), (1.0, 1.0)] {
            let c = (centre.0 + di * step, centre.1 + dj * step);
            // A refinement about a known speed stays within its box (its image is sized so).
            if s.prior_omega.is_some() && ((c.0 - seed.0).abs() > s.half_width_px || (c.1 - seed.1).abs() > s.half_width_px) {
                continue;
            }
            let score = axis_score(&fine_set, c.0, c.1, radius, &p, s.prior_omega, img);
            if score > best_score {
                (best_score, centre, moved) = (score, c, true);
            }
        }
        // Stay at this spacing while it improves; halve it once it does not.
        if !moved {
            step /= 2.0;
        }
    }
    Some(centre)
}

/// [`search_axis`]'s score of one centre: the batches' best objectives about it, each batch
/// searched over the whole speed range (a speed tracked from the last batch can lose a
/// spinning-up or slowing object, and score the right centre low) or, with `prior`, about
/// that speed, in images of `radius`.
pub fn axis_score(
    batches: &[crate::Coords],
    cx: f64,
    cy: f64,
    radius: f64,
    p: &crate::CmaxParams,
    prior: Option<f64>,
    img: &mut crate::WarpImage,
) -> f64 {
    batches
        .iter()
        .filter_map(|c| crate::estimate(&c.batch(&eventpro_events::Disc::circle(cx, cy, radius)), p, prior, img))
        .map(|e| e.objective)
        .sum()
}

/// The farthest of the events from (cx, cy), px.
pub fn reach(x: &[f32], y: &[f32], cx: f64, cy: f64) -> f64 {
    x.iter().zip(y).map(|(&a, &b)| (a as f64 - cx).powi(2) + (b as f64 - cy).powi(2)).fold(0.0, f64::max).sqrt()
}

/// Kåsa's circle fit: minimises Σ (u² + v² + D u + E v + F)² over centred coordinates
/// `u = x - mx`, `v = y - my`; `None` when the normal equations are singular (collinear
/// points).
fn kasa(points: &[(f64, f64)], mx: f64, my: f64) -> Option<(f64, f64, f64)> {
    let (mut suu, mut suv, mut svv, mut su, mut sv, mut n) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    let (mut suz, mut svz, mut sz) = (0.0, 0.0, 0.0);
    for &(x, y) in points {
        let (u, v) = (x - mx, y - my);
        let z = u * u + v * v;
        suu += u * u;
        suv += u * v;
        svv += v * v;
        su += u;
        sv += v;
        n += 1.0;
        suz += u * z;
        svz += v * z;
        sz += z;
    }
    // [suu suv su; suv svv sv; su sv n] [D E F]ᵀ = -[suz svz sz]ᵀ, by Cramer's rule.
    let a = [[suu, suv, su], [suv, svv, sv], [su, sv, n]];
    let b = [-suz, -svz, -sz];
    let det3 = |m: [[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let det = det3(a);
    let scale = suu.max(svv).max(1e-12);
    if det.abs() < 1e-9 * scale * scale * n {
        return None;
    }
    let solve = |col: usize| {
        let mut m = a;
        for (row, value) in m.iter_mut().zip(b) {
            row[col] = value;
        }
        det3(m) / det
    };
    let (d, e, f) = (solve(0), solve(1), solve(2));
    let (uc, vc) = (-d / 2.0, -e / 2.0);
    let r2 = uc * uc + vc * vc - f;
    (r2 > 0.0).then(|| (mx + uc, my + vc, r2.sqrt()))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A spot of `spot` px radius at `orbit` px from (cx, cy), turning at `hz` for `turns`
    /// turns, sampled as 4000 events on the spot's rim.
    fn spot(cx: f64, cy: f64, orbit: f64, hz: f64, turns: f64) -> (Vec<f32>, Vec<f32>, Vec<f32>) {
        let n = 4000;
        let (mut x, mut y, mut t) = (Vec::new(), Vec::new(), Vec::new());
        for k in 0..n {
            let ts = turns / hz * k as f64 / n as f64;
            let a = std::f64::consts::TAU * hz * ts;
            let b = k as f64 * 2.399; // golden-angle points around the spot
            x.push((cx + orbit * a.cos() + 3.0 * b.cos()) as f32);
            y.push((cy + orbit * a.sin() + 3.0 * b.sin()) as f32);
            t.push(ts as f32);
        }
        (x, y, t)
    }

    #[test]
    fn an_oblique_orbit_gives_its_ellipse_and_a_short_arc_a_circle() {
        let (ratio, angle) = (0.75f64, 0.3f64);
        let orbit = |turns: f64, n: usize| -> Vec<(f64, f64)> {
            (0..n)
                .map(|i| {
                    let a = std::f64::consts::TAU * turns * i as f64 / n as f64;
                    let (u, v) = (40.0 * a.cos(), 40.0 * ratio * a.sin());
                    (100.0 + u * angle.cos() - v * angle.sin(), 80.0 + u * angle.sin() + v * angle.cos())
                })
                .collect()
        };
        let c = fit_axis(&orbit(0.9, 48), 2.0, true).expect("fit");
        let circle_only = fit_axis(&orbit(0.9, 48), 2.0, false).expect("fit");
        assert_eq!(circle_only.axis_ratio, 1.0);
        assert!((c.cx - 100.0).abs() < 1e-6 && (c.cy - 80.0).abs() < 1e-6, "{c:?}");
        assert!((c.axis_ratio - ratio).abs() < 1e-6 && (c.major_angle_rad - angle).abs() < 1e-6, "{c:?}");
        assert!((c.orbit_px - 40.0).abs() < 1e-6, "{c:?}");
        // The same ellipse's centre is where the rectified orbit is a circle again.
        let disc = eventpro_events::Disc { cx: c.cx, cy: c.cy, radius: 40.0, axis_ratio: c.axis_ratio, major_angle_rad: c.major_angle_rad };
        for p in orbit(0.9, 48) {
            let (x, y) = disc.rectify(p.0, p.1);
            assert!(((x - 100.0).hypot(y - 80.0) - 40.0).abs() < 1e-6);
        }
        // A third of a turn: a circle, as before.
        let short = fit_axis(&orbit(0.33, 24), 2.0, true).expect("fit");
        assert_eq!(short.axis_ratio, 1.0);
        // A circular orbit keeps a ratio of 1 to within the fit's precision.
        let circle: Vec<(f64, f64)> = (0..48)
            .map(|i| {
                let a = std::f64::consts::TAU * 0.9 * i as f64 / 48.0;
                (100.0 + 40.0 * a.cos(), 80.0 + 40.0 * a.sin())
            })
            .collect();
        let round = fit_axis(&circle, 2.0, true).expect("fit");
        assert!((round.axis_ratio - 1.0).abs() < 1e-6, "{round:?}");
    }

    #[test]
    fn an_orbiting_spot_gives_its_axis_not_its_centroid() {
        // Less than one turn: the events' centroid is far from the axis.
        let (x, y, t) = spot(100.0, 80.0, 40.0, 19.6, 0.8);
        let (mx, my) = (x.iter().map(|&v| v as f64).sum::<f64>() / 4000.0, y.iter().map(|&v| v as f64).sum::<f64>() / 4000.0);
        assert!(((mx - 100.0).powi(2) + (my - 80.0).powi(2)).sqrt() > 5.0, "the centroid is off the axis");
        let AxisState::Known(c) = OrbitTracker::new(24, 2400, 0.0).update(&x, &y, &t, 2.0) else { panic!("no fit") };
        assert!((c.cx - 100.0).abs() < 0.2 && (c.cy - 80.0).abs() < 0.2, "{c:?}");
        assert!((c.orbit_px - 40.0).abs() < 0.2, "{c:?}");
        assert!((c.reach_px - 43.0).abs() < 0.1, "{c:?}");
        // The 24 slice centroids sit at the slices' middles: 23 / 24 of the 0.8 turn.
        assert!((c.arc_rad - 0.8 * std::f64::consts::TAU * 23.0 / 24.0).abs() < 0.02, "{c:?}");
    }

    #[test]
    fn a_symmetric_rotor_keeps_its_hub() {
        // Two opposite spots (a two-bladed rotor's tips): every slice's centroid is the hub.
        let (mut x, mut y, t) = spot(50.0, 60.0, 30.0, 50.0, 2.0);
        let (x2, y2, _) = spot(50.0, 60.0, -30.0, 50.0, 2.0);
        for k in 0..x.len() {
            if k % 2 == 1 {
                (x[k], y[k]) = (x2[k], y2[k]);
            }
        }
        let AxisState::Known(c) = OrbitTracker::new(24, 2400, 0.0).update(&x, &y, &t, 2.0) else { panic!("no fit") };
        assert_eq!(c.orbit_px, 0.0, "{c:?}");
        assert!((c.cx - 50.0).abs() < 0.5 && (c.cy - 60.0).abs() < 0.5, "{c:?}");
    }

    #[test]
    fn too_few_events_or_slices_give_none() {
        assert_eq!(OrbitTracker::new(24, 2400, 0.0).update(&[1.0, 2.0], &[1.0, 2.0], &[0.0, 1.0], 2.0), AxisState::NoData);
        let (x, y, t) = spot(0.0, 0.0, 10.0, 10.0, 1.0);
        assert_eq!(OrbitTracker::new(2, 2400, 0.0).update(&x, &y, &t, 2.0), AxisState::NoData);
    }
    /// Events of a bar through a hub at (60, 50) turning at `omega`, 1000 per 40 ms batch,
    /// seen through a window that cuts off everything right of x = 64: their centroid is far
    /// from the hub.
    fn cropped_bar(omega: f64, batches: usize) -> Vec<crate::Coords> {
        let mut rng = 12345u64;
        let mut uniform = move || {
            rng = rng.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (rng >> 11) as f64 / (1u64 << 53) as f64
        };
        (0..batches)
            .map(|b| {
                let mut c = crate::Coords::default();
                while c.x.len() < 1000 {
                    let t = uniform() * 0.04;
                    let (r, w) = (uniform() * 80.0 - 40.0, uniform() * 2.0 - 1.0);
                    let a = omega * (b as f64 * 0.04 + t);
                    let (x, y) = (60.0 + r * a.cos() - w * a.sin(), 50.0 + r * a.sin() + w * a.cos());
                    if x < 64.0 {
                        c.x.push(x as f32);
                        c.y.push(y as f32);
                        c.t_s.push((t - 0.02) as f32);
                    }
                }
                c
            })
            .collect()
    }

    #[test]
    fn a_refinement_at_a_known_speed_finds_a_nearby_hub() {
        let omega = 6.0 * std::f64::consts::TAU;
        let batches = cropped_bar(omega, 4);
        let p = crate::CmaxParams { rpm_min: 30.0, rpm_max: 3000.0, ..crate::CmaxParams::default() };
        // 3 px off the hub, searched within 4 px at about the speed (5 % off): each candidate
        // a tracked estimate, not a scan of the whole range.
        let s =
            AxisSearch { half_width_px: 4.0, coarse_step_px: 2.0, coarse_events: 400, fine_events: 2000, prior_omega: Some(omega * 1.05) };
        let (cx, cy) = search_axis(&batches, (57.5, 51.5), 45.0, &s, &p, &mut crate::WarpImage::default()).expect("batches");
        assert!((cx - 60.0).abs() <= 1.0 && (cy - 50.0).abs() <= 1.0, "found ({cx}, {cy}) for (60, 50)");
    }

    #[test]
    fn a_search_finds_the_hub_of_a_bar_seen_in_part() {
        let omega = 6.0 * std::f64::consts::TAU;
        // Each batch turns the bar by 1.5 rad: a centre error of δ smears the warped bar by
        // about δ times that, so the batches must turn by a good part of a radian.
        let batches = cropped_bar(omega, 4);
        let n = batches.iter().map(|b| b.x.len()).sum::<usize>() as f64;
        let mx = batches.iter().flat_map(|b| &b.x).map(|&v| v as f64).sum::<f64>() / n;
        assert!(60.0 - mx > 8.0, "the events' centroid ({mx}) is not the hub");
        let my = batches.iter().flat_map(|b| &b.y).map(|&v| v as f64).sum::<f64>() / n;
        let p = crate::CmaxParams { rpm_min: 30.0, rpm_max: 3000.0, ..crate::CmaxParams::default() };
        let s = AxisSearch { half_width_px: 24.0, coarse_step_px: 4.0, coarse_events: 400, fine_events: 2000, prior_omega: None };
        let (cx, cy) = search_axis(&batches, (mx, my), 45.0, &s, &p, &mut crate::WarpImage::default()).expect("batches");
        assert!((cx - 60.0).abs() <= 1.0 && (cy - 50.0).abs() <= 1.0, "found ({cx}, {cy}) for (60, 50)");
        // About the hub the speed comes out, about the centroid not (by the variance objective
        // the search uses: the exponential r_acc favours 4 % slow on this synthetic bar).
        let b = batches[3].batch(&eventpro_events::Disc::circle(cx, cy, 45.0));
        let p = crate::CmaxParams { objective: crate::Objective::SumOfSquares, ..p };
        let e = crate::estimate(&b, &p, None, &mut crate::WarpImage::default()).expect("estimate");
        // A pixel off the hub of a 40 px bar costs a few per cent (0.5 % about the hub itself).
        assert!((e.omega.abs() - omega).abs() / omega < 0.05, "{} rad/s for {omega}", e.omega);
        let centroid = batches[3].batch(&eventpro_events::Disc::circle(mx, my, 45.0));
        let off = crate::estimate(&centroid, &p, None, &mut crate::WarpImage::default()).expect("estimate");
        assert!((off.omega.abs() - omega).abs() / omega > 0.05, "{} rad/s about the centroid", off.omega);
    }
}

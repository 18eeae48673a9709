//! The Ev-Tach baseline (Zhao et al. 2023; paper section 5.2), rebuilt from its description
//! (no public code): consecutive slices of a propeller's events are 2-D point clouds about
//! the rotor centre; iterative closest point (ICP) registers each slice onto the previous
//! one, and the rotation between them over the slice interval is the speed.
//!
//! Our choices, each a parameter where it matters:
//! - correspondences: each point of the previous slice, moved by the current transform, to
//!   its nearest neighbour in the current slice (a 2-D k-d tree over the current slice);
//! - outlier rejection: pairs farther apart than `reject_factor` times the median pair
//!   distance are dropped in each iteration;
//! - the rigid transform (rotation and translation; with `translation` off, the rotation
//!   about the rotor centre alone) minimising the (optionally time-weighted) squared
//!   distances: the SVD solution of the 2x2 cross-covariance, in closed form for 2-D;
//! - convergence when the rotation changes by less than `tol_rad` and the translation by
//!   less than `tol_px`, or after `max_iter` iterations;
//! - the first registration starts from no rotation, later ones from the previous speed
//!   times the interval; an n-blade rotor looks the same every 2 pi / n, so the angle is
//!   taken modulo 2 pi / n nearest the previous speed's angle (the first: nearest zero).

/// A static 2-D k-d tree for nearest-neighbour queries.
pub struct KdTree {
    /// Points in tree order: each subtree is a contiguous range whose middle is its root.
    points: Vec<[f64; 2]>,
}

impl KdTree {
    pub fn new(points: &[[f64; 2]]) -> KdTree {
        let mut pts = points.to_vec();
        build(&mut pts, 0);
        KdTree { points: pts }
    }

    /// The nearest point to `q` and its squared distance (`None` for an empty tree).
    pub fn nearest(&self, q: [f64; 2]) -> Option<([f64; 2], f64)> {
        let mut best = None;
        search(&self.points, 0, q, &mut best);
        best
    }
}

fn build(pts: &mut [[f64; 2]], axis: usize) {
    if pts.len() <= 1 {
        return;
    }
    let mid = pts.len() / 2;
    pts.select_nth_unstable_by(mid, |a, b| a[axis].total_cmp(&b[axis]));
    let (left, right) = pts.split_at_mut(mid);
    build(left, 1 - axis);
    build(&mut right[1..], 1 - axis);
}

fn search(pts: &[[f64; 2]], axis: usize, q: [f64; 2], best: &mut Option<([f64; 2], f64)>) {
    if pts.is_empty() {
        return;
    }
    let mid = pts.len() / 2;
    let p = pts[mid];
    let d2 = (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2);
    if best.is_none_or(|b| d2 < b.1) {
        *best = Some((p, d2));
    }
    let diff = q[axis] - p[axis];
    let (near, far) = if diff < 0.0 { (&pts[..mid], &pts[mid + 1..]) } else { (&pts[mid + 1..], &pts[..mid]) };
    search(near, 1 - axis, q, best);
    if best.is_none_or(|b| diff * diff < b.1) {
        search(far, 1 - axis, q, best);
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct IcpParams {
    /// Estimate a translation with the rotation (the rigid transform); without, the
    /// rotation is about the origin (the rotor centre the segmentation found).
    pub translation: bool,
    pub max_iter: u32,
    pub tol_rad: f64,
    pub tol_px: f64,
    pub reject_factor: f64,
}

impl Default for IcpParams {
    fn default() -> Self {
        IcpParams { translation: true, max_iter: 30, tol_rad: 1e-6, tol_px: 1e-4, reject_factor: 2.5 }
    }
}

/// The rigid transform `q = R(angle) p + t` found by ICP.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rigid {
    pub angle: f64,
    pub t: [f64; 2],
    pub iterations: u32,
    /// Pairs kept in the last iteration.
    pub pairs: usize,
}

/// A correspondence: source point, its nearest target point, weight, squared distance.
type Pair = ([f64; 2], [f64; 2], f64, f64);

/// Registers `from` (with per-point weights) onto `to`, starting at rotation `angle0`.
/// `None` when either cloud is empty or no pair survives rejection.
pub fn icp(from: &[[f64; 2]], weights: &[f64], to: &KdTree, angle0: f64, p: &IcpParams) -> Option<Rigid> {
    if from.is_empty() {
        return None;
    }
    let (mut angle, mut t) = (angle0, [0.0, 0.0]);
    let mut pairs: Vec<Pair> = Vec::with_capacity(from.len());
    for iteration in 1..=p.max_iter {
        let (s, c) = angle.sin_cos();
        pairs.clear();
        for (a, &w) in from.iter().zip(weights) {
            let moved = [c * a[0] - s * a[1] + t[0], s * a[0] + c * a[1] + t[1]];
            let (b, d2) = to.nearest(moved)?;
            pairs.push((*a, b, w, d2));
        }
        let mut d2s: Vec<f64> = pairs.iter().map(|x| x.3).collect();
        let mid = d2s.len() / 2;
        let median = *d2s.select_nth_unstable_by(mid, f64::total_cmp).1;
        let limit = p.reject_factor.powi(2) * median.max(1e-12);
        let kept: Vec<_> = pairs.iter().filter(|x| x.3 <= limit).collect();
        let wsum: f64 = kept.iter().map(|x| x.2).sum();
        if kept.is_empty() || wsum <= 0.0 {
            return None;
        }
        let mean = |f: &dyn Fn(&Pair) -> [f64; 2]| {
            kept.iter().fold([0.0, 0.0], |m, x| {
                let v = f(x);
                [m[0] + x.2 * v[0] / wsum, m[1] + x.2 * v[1] / wsum]
            })
        };
        let (pa, pb) = if p.translation { (mean(&|x| x.0), mean(&|x| x.1)) } else { ([0.0, 0.0], [0.0, 0.0]) };
        // Cross-covariance H = sum w (a - pa)(b - pb)^T; the optimal rotation angle is
        // atan2(H01 - H10, H00 + H11) (the 2-D case of the SVD solution).
        let (mut h00, mut h01, mut h10, mut h11) = (0.0, 0.0, 0.0, 0.0);
        for x in &kept {
            let (ax, ay, bx, by) = (x.0[0] - pa[0], x.0[1] - pa[1], x.1[0] - pb[0], x.1[1] - pb[1]);
            h00 += x.2 * ax * bx;
            h01 += x.2 * ax * by;
            h10 += x.2 * ay * bx;
            h11 += x.2 * ay * by;
        }
        let new_angle = (h01 - h10).atan2(h00 + h11);
        let (s, c) = new_angle.sin_cos();
        let new_t = [pb[0] - (c * pa[0] - s * pa[1]), pb[1] - (s * pa[0] + c * pa[1])];
        let moved = (new_t[0] - t[0]).hypot(new_t[1] - t[1]);
        let turned = wrap(new_angle - angle).abs();
        (angle, t) = (new_angle, new_t);
        if turned < p.tol_rad && moved < p.tol_px || iteration == p.max_iter {
            return Some(Rigid { angle, t, iterations: iteration, pairs: kept.len() });
        }
    }
    None
}

/// `a` wrapped to (-pi, pi].
pub fn wrap(a: f64) -> f64 {
    let w = a.rem_euclid(std::f64::consts::TAU);
    if w > std::f64::consts::PI { w - std::f64::consts::TAU } else { w }
}

/// The rotation `angle` plus the multiple of `2 pi / blades` nearest `expected`.
pub fn unalias(angle: f64, blades: u32, expected: f64) -> f64 {
    let period = std::f64::consts::TAU / blades.max(1) as f64;
    angle + ((expected - angle) / period).round() * period
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kd_tree_matches_brute_force() {
        let pts: Vec<[f64; 2]> = (0..500).map(|i| [((i * 37) % 101) as f64 * 0.7, ((i * 91) % 89) as f64 * 1.3]).collect();
        let tree = KdTree::new(&pts);
        for q in [[3.3, 4.4], [70.0, 10.0], [-5.0, 200.0], [35.1, 57.2]] {
            let brute = pts.iter().map(|p| (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).fold(f64::INFINITY, f64::min);
            let (_, d2) = tree.nearest(q).expect("point");
            assert!((d2 - brute).abs() < 1e-12, "{q:?}: {d2} vs {brute}");
        }
    }

    #[test]
    fn icp_recovers_a_known_rotation() {
        // An asymmetric blob (two bars and a dot) rotated by 0.2 rad about the origin.
        let mut from = Vec::new();
        for i in 0..60 {
            let r = 5.0 + i as f64 * 0.4;
            from.push([r, 0.3 * (i % 3) as f64]);
            from.push([-0.2 * (i % 2) as f64, -r * 0.6]);
        }
        from.push([10.0, 10.0]);
        let (s, c) = 0.2f64.sin_cos();
        let to: Vec<[f64; 2]> = from.iter().map(|p| [c * p[0] - s * p[1], s * p[0] + c * p[1]]).collect();
        let tree = KdTree::new(&to);
        let w = vec![1.0; from.len()];
        let r = icp(&from, &w, &tree, 0.15, &IcpParams::default()).expect("registration");
        assert!((r.angle - 0.2).abs() < 1e-6, "{r:?}");
        assert!(r.t[0].abs() < 1e-6 && r.t[1].abs() < 1e-6, "{r:?}");
    }

    #[test]
    fn unalias_picks_the_blade_multiple_nearest_the_expectation() {
        let pi = std::f64::consts::PI;
        assert!((unalias(0.1, 2, 0.1 + pi) - (0.1 + pi)).abs() < 1e-12);
        assert!((unalias(0.1, 2, 0.0) - 0.1).abs() < 1e-12);
        assert!((unalias(-0.3, 3, 1.8) - (-0.3 + 2.0 * pi / 3.0)).abs() < 1e-12);
        assert!((wrap(3.5 * pi) + 0.5 * pi).abs() < 1e-12);
    }
}

//! K-means on event coordinates (paper section 3.1.2): Lloyd iterations, warm-started from
//! the previous window's centroids so propeller ids stay stable; the first window starts
//! from a deterministic farthest-point traversal (the point farthest from the mean, then
//! repeatedly the point farthest from the chosen centres), which separates distinct rotors
//! without randomness.

/// Centroids after at most `max_iter` Lloyd iterations from `init`; `labels[i]` is the
/// centroid of point `i`. Points are `(x, y)`.
pub fn lloyd(points: &[[f32; 2]], init: &[[f64; 2]], max_iter: usize, labels: &mut Vec<u32>) -> Vec<[f64; 2]> {
    let k = init.len();
    let mut c = init.to_vec();
    labels.clear();
    labels.resize(points.len(), 0);
    if k == 0 || points.is_empty() {
        return c;
    }
    for _ in 0..max_iter {
        let mut sum = vec![[0.0f64; 3]; k];
        let mut changed = false;
        for (i, p) in points.iter().enumerate() {
            let (x, y) = (p[0] as f64, p[1] as f64);
            let best = nearest(x, y, &c);
            if labels[i] != best.1 {
                changed = true;
                labels[i] = best.1;
            }
            let s = &mut sum[best.1 as usize];
            s[0] += x;
            s[1] += y;
            s[2] += 1.0;
        }
        for (cj, s) in c.iter_mut().zip(&sum) {
            if s[2] > 0.0 {
                *cj = [s[0] / s[2], s[1] / s[2]];
            }
        }
        if !changed {
            break;
        }
    }
    c
}

/// Mean shift with a flat disc kernel: `iters` times, `c` becomes the mean of the points
/// `(x[i], y[i])` within `radius` of it (unchanged when none are).
pub fn disc_mean(x: &[u16], y: &[u16], mut c: [f64; 2], radius: f64, iters: usize) -> [f64; 2] {
    let r2 = radius * radius;
    for _ in 0..iters {
        let (mut sx, mut sy, mut n) = (0.0, 0.0, 0usize);
        for (&px, &py) in x.iter().zip(y) {
            let (dx, dy) = (px as f64 - c[0], py as f64 - c[1]);
            if dx * dx + dy * dy <= r2 {
                sx += dx;
                sy += dy;
                n += 1;
            }
        }
        if n == 0 {
            break;
        }
        c = [c[0] + sx / n as f64, c[1] + sy / n as f64];
    }
    c
}

/// Whether each point lies in a dense cell of a `cell_px` grid: a cell holding at least
/// `fraction` of the 90th-percentile count of occupied cells. Farthest-point starts and
/// Lloyd iterations over all points chase isolated noise events; over these they stay on
/// the rotors.
pub fn dense_mask(points: &[[f32; 2]], cell_px: f32, fraction: f64) -> Vec<bool> {
    if points.is_empty() {
        return Vec::new();
    }
    let cell = |v: f32| crate::sample::floor(v / cell_px);
    let (mut lo, mut hi) = ([i64::MAX; 2], [i64::MIN; 2]);
    for p in points {
        for a in 0..2 {
            lo[a] = lo[a].min(cell(p[a]));
            hi[a] = hi[a].max(cell(p[a]));
        }
    }
    let cols = (hi[0] - lo[0] + 1) as usize;
    let rows = (hi[1] - lo[1] + 1) as usize;
    let index: Vec<usize> = points.iter().map(|p| (cell(p[1]) - lo[1]) as usize * cols + (cell(p[0]) - lo[0]) as usize).collect();
    // Sensor coordinates keep the grid small; a far-flung point set falls back to a map.
    let (per_point, mut occupied): (Vec<u32>, Vec<u32>) = if cols.saturating_mul(rows) <= 1 << 22 {
        let mut grid = vec![0u32; cols * rows];
        for &i in &index {
            grid[i] += 1;
        }
        (index.iter().map(|&i| grid[i]).collect(), grid.into_iter().filter(|&c| c > 0).collect())
    } else {
        let mut map: std::collections::HashMap<usize, u32> = std::collections::HashMap::new();
        for &i in &index {
            *map.entry(i).or_insert(0) += 1;
        }
        (index.iter().map(|i| map.get(i).copied().unwrap_or(0)).collect(), map.into_values().collect())
    };
    let rank = (occupied.len() - 1) * 9 / 10;
    let p90 = *occupied.select_nth_unstable(rank).1;
    let min = (fraction * p90 as f64).max(1.0);
    per_point.iter().map(|&c| c as f64 >= min).collect()
}

/// The points in dense cells (see [`dense_mask`]).
pub fn dense_points(points: &[[f32; 2]], cell_px: f32, fraction: f64) -> Vec<[f32; 2]> {
    points.iter().zip(dense_mask(points, cell_px, fraction)).filter(|(_, d)| *d).map(|(p, _)| *p).collect()
}

/// The squared distance to the nearest centre and its index (the first of equals).
#[inline]
fn nearest(x: f64, y: f64, centres: &[[f64; 2]]) -> (f64, u32) {
    let mut best = (f64::INFINITY, 0u32);
    for (j, c) in centres.iter().enumerate() {
        let d = (x - c[0]).powi(2) + (y - c[1]).powi(2);
        if d < best.0 {
            best = (d, j as u32);
        }
    }
    best
}

/// Index of the nearest centre to each point and the squared distance to it.
pub fn assign_nearest(points: &[[f32; 2]], centres: &[[f64; 2]]) -> (Vec<u32>, Vec<f64>) {
    let mut labels = Vec::with_capacity(points.len());
    let mut dist = Vec::with_capacity(points.len());
    for p in points {
        let best = nearest(p[0] as f64, p[1] as f64, centres);
        labels.push(best.1);
        dist.push(best.0);
    }
    (labels, dist)
}

/// Deterministic starting centres for `k` clusters.
pub fn farthest_point_init(points: &[[f32; 2]], k: usize) -> Vec<[f64; 2]> {
    if points.is_empty() || k == 0 {
        return Vec::new();
    }
    let n = points.len() as f64;
    let mean = points.iter().fold([0.0, 0.0], |m, p| [m[0] + p[0] as f64 / n, m[1] + p[1] as f64 / n]);
    let far = |from: &[[f64; 2]]| {
        points
            .iter()
            .map(|p| {
                let d = from.iter().map(|c| (p[0] as f64 - c[0]).powi(2) + (p[1] as f64 - c[1]).powi(2)).fold(f64::INFINITY, f64::min);
                (d, [p[0] as f64, p[1] as f64])
            })
            .fold((f64::NEG_INFINITY, [0.0, 0.0]), |a, b| if b.0 > a.0 { b } else { a })
            .1
    };
    let mut centres = vec![far(&[mean])];
    while centres.len() < k {
        centres.push(far(&centres));
    }
    if k == 1 {
        centres[0] = mean;
    }
    centres
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dense_points_drop_isolated_noise() {
        let mut pts: Vec<[f32; 2]> = (0..200).map(|i| [100.0 + (i % 10) as f32 * 0.3, 50.0 + (i / 10) as f32 * 0.2]).collect();
        pts.extend((0..200).map(|i| [300.0 + (i % 10) as f32 * 0.3, 80.0 + (i / 10) as f32 * 0.2]));
        pts.extend([[5.0, 5.0], [600.0, 400.0], [900.0, 10.0]]);
        let dense = dense_points(&pts, 8.0, 0.2);
        assert_eq!(dense.len(), 400, "the three isolated points go");
        let c = farthest_point_init(&dense, 2);
        assert!(c.iter().any(|c| c[0] < 110.0) && c.iter().any(|c| c[0] > 290.0), "{c:?}");
    }

    #[test]
    fn disc_mean_ignores_points_beyond_the_disc() {
        // A ring of 8 points about (50, 50) plus a far cluster that pulls the plain mean away.
        let ring = [(60, 50), (40, 50), (50, 60), (50, 40), (57, 57), (43, 43), (57, 43), (43, 57)];
        let (mut x, mut y): (Vec<u16>, Vec<u16>) = ring.iter().copied().unzip();
        x.extend([90, 91, 92]);
        y.extend([50, 50, 50]);
        let c = disc_mean(&x, &y, [52.0, 50.0], 15.0, 5);
        assert!((c[0] - 50.0).abs() < 1e-9 && (c[1] - 50.0).abs() < 1e-9, "{c:?}");
        assert_eq!(disc_mean(&x, &y, [52.0, 50.0], 15.0, 0), [52.0, 50.0], "0 iterations: unchanged");
    }

    #[test]
    fn separates_two_blobs_and_keeps_ids_when_warm_started() {
        let mut pts = Vec::new();
        for i in 0..100 {
            let a = i as f32 * 0.1;
            pts.push([10.0 + a.cos(), 10.0 + a.sin()]);
            pts.push([50.0 + a.cos(), 20.0 + a.sin()]);
        }
        let mut labels = Vec::new();
        let c = lloyd(&pts, &farthest_point_init(&pts, 2), 20, &mut labels);
        let mut sorted = c.clone();
        sorted.sort_by(|a, b| a[0].total_cmp(&b[0]));
        assert!((sorted[0][0] - 10.0).abs() < 0.1 && (sorted[1][0] - 50.0).abs() < 0.1, "{c:?}");
        // Warm start from swapped centres keeps that order.
        let swapped = vec![c[1], c[0]];
        let again = lloyd(&pts, &swapped, 20, &mut labels);
        assert!((again[0][0] - c[1][0]).abs() < 1e-9);
    }
}

/// How [`infer_k`] chose: the k and the mean silhouette of each k tried (2 and up).
#[derive(Clone, Debug, PartialEq)]
pub struct KChoice {
    pub k: usize,
    pub silhouettes: Vec<(usize, f64)>,
}

/// Points the silhouette is computed on at most (it is quadratic in them).
pub const INFER_MAX_POINTS: usize = 1500;

/// The number of clusters for an unknown drone (the paper takes K as known; this option is
/// ours): for each k in 2..=`max_k`, k-means by linfa-clustering (k-means++ starts, the
/// best of 4 runs, seeded) and the mean silhouette of its labels (linfa's
/// `SilhouetteScore`); the k with the highest silhouette wins when that reaches
/// `min_silhouette`, else the points are one cluster. Separate rotor discs score 0.6 and
/// more; one disc cut in parts scores about 0.4 (a filled disc has no gap to cut at).
/// Points beyond [`INFER_MAX_POINTS`] are thinned evenly.
pub fn infer_k(points: &[[f32; 2]], max_k: usize, min_silhouette: f64, seed: u64) -> KChoice {
    use linfa::prelude::*;
    use linfa_clustering::KMeans;
    use rand::SeedableRng;

    let stride = points.len().div_ceil(INFER_MAX_POINTS).max(1);
    let thinned: Vec<[f64; 2]> = points.iter().step_by(stride).map(|p| [p[0] as f64, p[1] as f64]).collect();
    let records = ndarray::Array2::from_shape_fn((thinned.len(), 2), |(i, j)| thinned[i][j]);
    let mut silhouettes = Vec::new();
    for k in 2..=max_k.min(thinned.len().saturating_sub(1)) {
        let data = DatasetBase::from(records.clone());
        let rng = rand_pcg::Pcg64::seed_from_u64(seed ^ k as u64);
        let Ok(model) = KMeans::params_with_rng(k, rng).n_runs(4).max_n_iterations(100).tolerance(1e-4).fit(&data) else { continue };
        let labelled = model.predict(data);
        if let Ok(s) = labelled.silhouette_score() {
            silhouettes.push((k, s));
        }
    }
    let best = silhouettes.iter().copied().filter(|s| s.1.is_finite()).max_by(|a, b| a.1.total_cmp(&b.1));
    let k = match best {
        Some((k, s)) if s >= min_silhouette => k,
        _ => 1,
    };
    KChoice { k, silhouettes }
}

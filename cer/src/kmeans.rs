//! K-means on event coordinates (paper section 3.1.2): Lloyd iterations, warm-started from
//! the previous window's centroids so propeller ids stay stable; the first window starts
//! from a deterministic farthest-point traversal (the point farthest from the mean, then
//! repeatedly the point farthest from the chosen centres), which separates distinct rotors
//! without randomness.

use eventpro_events::with_avx2;

/// Centroids after at most `max_iter` Lloyd iterations from `init`; `labels[i]` is the
/// centroid of pixel `(x[i], y[i])`. Each iteration labels the pixels as [`assign_nearest`]
/// does, then moves each centroid to its pixels' mean, their sums kept exact in integers (no
/// float chain to wait on, and the same means in any order).
pub fn lloyd(x: &[u16], y: &[u16], init: &[[f64; 2]], max_iter: usize, labels: &mut Vec<u32>) -> Vec<[f64; 2]> {
    let k = init.len();
    let mut c = init.to_vec();
    let n = x.len().min(y.len());
    labels.clear();
    labels.resize(n, 0);
    if k == 0 || n == 0 {
        return c;
    }
    let (mut next, mut dist2) = (Vec::new(), Vec::new());
    for _ in 0..max_iter {
        assign_nearest(&x[..n], &y[..n], &c, &mut next, &mut dist2);
        let changed = next != *labels;
        std::mem::swap(labels, &mut next);
        let mut sums = vec![[0u64; 3]; k];
        for ((&l, &px), &py) in labels.iter().zip(x).zip(y) {
            let s = &mut sums[l as usize];
            s[0] += px as u64;
            s[1] += py as u64;
            s[2] += 1;
        }
        for (cj, s) in c.iter_mut().zip(&sums) {
            if s[2] > 0 {
                *cj = [s[0] as f64 / s[2] as f64, s[1] as f64 / s[2] as f64];
            }
        }
        if !changed {
            break;
        }
    }
    c
}

/// Mean shift with a flat disc kernel: `iters` times, `c` becomes the mean of the points
/// `(x[i], y[i])` within `radius` of it (unchanged when none are). The points are integer
/// pixels, so their sums are kept exact in integers: the loop has no float chain to wait on
/// and vectorises (AVX2 where the CPU has it).
pub fn disc_mean(x: &[u16], y: &[u16], mut c: [f64; 2], radius: f64, iters: usize) -> [f64; 2] {
    let r2 = radius * radius;
    for _ in 0..iters {
        let (sx, sy, n) = pixels_within(x, y, c, r2);
        if n == 0 {
            break;
        }
        c = [sx as f64 / n as f64, sy as f64 / n as f64];
    }
    c
}

with_avx2! {
    /// Sums of x and y, and the count, of the pixels within `sqrt(r2)` of `c`.
    fn pixels_within(x: &[u16], y: &[u16], c: [f64; 2], r2: f64) -> (u64, u64, u64) = pixels_within_portable;
}

#[inline(always)]
fn pixels_within_portable(x: &[u16], y: &[u16], c: [f64; 2], r2: f64) -> (u64, u64, u64) {
    let y = &y[..x.len()];
    let (mut sx, mut sy, mut n) = (0u64, 0u64, 0u64);
    for i in 0..x.len() {
        let (dx, dy) = (x[i] as f64 - c[0], y[i] as f64 - c[1]);
        let inside = u64::from(dx * dx + dy * dy <= r2);
        sx += inside * x[i] as u64;
        sy += inside * y[i] as u64;
        n += inside;
    }
    (sx, sy, n)
}

/// The grid behind [`DenseGrid::mask`], kept between windows so a window allocates nothing.
#[derive(Clone, Debug, Default)]
pub struct DenseGrid {
    cells: Vec<u32>,
    counts: Vec<u32>,
    counts_odd: Vec<u32>,
    occupied: Vec<u32>,
}

/// Cells beyond which the grid counts only the occupied ones (two events at opposite corners
/// of a huge sensor would otherwise ask for a quarter gigabyte).
const MAX_GRID_CELLS: usize = 1 << 22;

impl DenseGrid {
    /// Whether each event's pixel `(x[i], y[i])` lies in a dense cell of a grid of
    /// `2^cell_shift` px cells: a cell holding at least `fraction` of the 90th-percentile
    /// count of occupied cells. Farthest-point starts and Lloyd iterations over all events
    /// chase isolated noise; over these they stay on the rotors. Integer cells and counts:
    /// it runs on every event of every window.
    pub fn mask(&mut self, x: &[u16], y: &[u16], cell_shift: u32, fraction: f64, dense: &mut Vec<bool>) {
        dense.clear();
        let (Some((x_lo, x_hi)), Some((y_lo, y_hi))) = (min_max(x), min_max(y)) else { return };
        let (col0, row0) = ((x_lo >> cell_shift) as u32, (y_lo >> cell_shift) as u32);
        let cols = (x_hi >> cell_shift) as u32 - col0 + 1;
        let rows = (y_hi >> cell_shift) as u32 - row0 + 1;
        self.cells.clear();
        self.cells.extend(x.iter().zip(y).map(|(&px, &py)| ((py >> cell_shift) as u32 - row0) * cols + ((px >> cell_shift) as u32 - col0)));
        // A far-flung set's cells are renumbered densely (in order of appearance) first.
        let n_cells = if (cols as usize) * (rows as usize) <= MAX_GRID_CELLS {
            (cols * rows) as usize
        } else {
            let mut ids = std::collections::HashMap::new();
            for c in &mut self.cells {
                let next = ids.len() as u32;
                *c = *ids.entry(*c).or_insert(next);
            }
            ids.len()
        };
        // Two tallies, events taking turns: consecutive events often share a cell, and one
        // tally made each count wait for the one before it (its load waits on the store).
        self.counts.clear();
        self.counts.resize(n_cells, 0);
        self.counts_odd.clear();
        self.counts_odd.resize(n_cells, 0);
        let (pairs, last) = self.cells.as_chunks::<2>();
        for &[even, odd] in pairs {
            self.counts[even as usize] += 1;
            self.counts_odd[odd as usize] += 1;
        }
        if let Some(&c) = last.first() {
            self.counts[c as usize] += 1;
        }
        for (n, odd) in self.counts.iter_mut().zip(&self.counts_odd) {
            *n += odd;
        }
        self.occupied.clear();
        self.occupied.extend(self.counts.iter().copied().filter(|&n| n > 0));
        let min_count = threshold(&mut self.occupied, fraction);
        dense.extend(self.cells.iter().map(|&c| self.counts[c as usize] >= min_count));
    }
}

/// The least count of a dense cell: `fraction` of the occupied cells' 90th percentile, at
/// least one event.
fn threshold(occupied: &mut [u32], fraction: f64) -> u32 {
    let rank = (occupied.len() - 1) * 9 / 10;
    let p90 = *occupied.select_nth_unstable(rank).1;
    // A count (an integer) reaches a real threshold exactly when it reaches its ceiling.
    (fraction * p90 as f64).max(1.0).ceil() as u32
}

fn min_max(v: &[u16]) -> Option<(u16, u16)> {
    let first = *v.first()?;
    Some(v.iter().fold((first, first), |(lo, hi), &a| (lo.min(a), hi.max(a))))
}

/// The events' pixels in dense cells (see [`DenseGrid::mask`]), as points.
pub fn dense_points(x: &[u16], y: &[u16], cell_shift: u32, fraction: f64) -> Vec<[f32; 2]> {
    let mut dense = Vec::new();
    DenseGrid::default().mask(x, y, cell_shift, fraction, &mut dense);
    x.iter().zip(y).zip(dense).filter(|(_, d)| *d).map(|((&x, &y), _)| [x as f32, y as f32]).collect()
}

with_avx2! {
    /// Index of the nearest centre to each pixel `(x[i], y[i])` and the squared distance to it,
    /// into `labels` and `dist2`: the first centre of those equally near (strictly nearer ones
    /// replace it).
    pub fn assign_nearest(x: &[u16], y: &[u16], centres: &[[f64; 2]], labels: &mut Vec<u32>, dist2: &mut Vec<f64>) = assign_nearest_portable;
}

/// Pixels a chunk of [`assign_nearest`] holds in registers.
const NEAREST_LANES: usize = 8;

/// Chunks of [`NEAREST_LANES`] pixels, every centre tried on a chunk before the next (the
/// lanes' loop vectorises), keeping the nearest so far; a pixel's centres are tried in order,
/// so a tie goes to the first. (A pass over every pixel per centre read and wrote each
/// pixel's running nearest K times: with six rotors most of its time was memory.)
#[inline(always)]
fn assign_nearest_portable(x: &[u16], y: &[u16], centres: &[[f64; 2]], labels: &mut Vec<u32>, dist2: &mut Vec<f64>) {
    let n = x.len();
    labels.clear();
    labels.resize(n, 0);
    dist2.clear();
    dist2.resize(n, f64::INFINITY);
    let (y, labels, dist2) = (&y[..n], &mut labels[..n], &mut dist2[..n]);
    let whole = n - n % NEAREST_LANES;
    for ((x, y), (labels, dist2)) in x[..whole]
        .chunks_exact(NEAREST_LANES)
        .zip(y[..whole].chunks_exact(NEAREST_LANES))
        .zip(labels[..whole].chunks_exact_mut(NEAREST_LANES).zip(dist2[..whole].chunks_exact_mut(NEAREST_LANES)))
    {
        nearest_of_chunk(x, y, centres, labels, dist2);
    }
    nearest_of_chunk(&x[whole..], &y[whole..], centres, &mut labels[whole..], &mut dist2[whole..]);
}

/// [`assign_nearest_portable`] on one chunk of at most [`NEAREST_LANES`] pixels.
#[inline(always)]
fn nearest_of_chunk(x: &[u16], y: &[u16], centres: &[[f64; 2]], labels: &mut [u32], dist2: &mut [f64]) {
    let mut best = [f64::INFINITY; NEAREST_LANES];
    let mut label = [0u32; NEAREST_LANES];
    let (mut xs, mut ys) = ([0.0; NEAREST_LANES], [0.0; NEAREST_LANES]);
    for (k, (&px, &py)) in x.iter().zip(y).enumerate().take(NEAREST_LANES) {
        (xs[k], ys[k]) = (px as f64, py as f64);
    }
    for (j, c) in centres.iter().enumerate() {
        for k in 0..NEAREST_LANES {
            let d = (xs[k] - c[0]).powi(2) + (ys[k] - c[1]).powi(2);
            let closer = d < best[k];
            best[k] = if closer { d } else { best[k] };
            label[k] = if closer { j as u32 } else { label[k] };
        }
    }
    let m = labels.len();
    labels.copy_from_slice(&label[..m]);
    dist2.copy_from_slice(&best[..m]);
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
        // Two blobs of 200 events on 4 pixels each, and three lone events far away.
        let mut pixels: Vec<(u16, u16)> = (0..200).map(|i| (100 + i % 2, 50 + (i / 2) % 2)).collect();
        pixels.extend((0..200).map(|i| (300 + i % 2, 80 + (i / 2) % 2)));
        pixels.extend([(5, 5), (600, 400), (900, 10)]);
        let (x, y): (Vec<u16>, Vec<u16>) = pixels.into_iter().unzip();
        let dense = dense_points(&x, &y, 3, 0.2);
        assert_eq!(dense.len(), 400, "the three isolated points go");
        let c = farthest_point_init(&dense, 2);
        assert!(c.iter().any(|c| c[0] < 110.0) && c.iter().any(|c| c[0] > 290.0), "{c:?}");
    }

    #[test]
    fn a_cell_is_dense_from_its_share_of_the_p90_count() {
        // Ten cells of 8 px holding 1..=10 events: p90 (rank 8 of 0..9) is 9, so with a 0.3
        // share a cell needs ceil(2.7) = 3 events.
        let (mut x, mut y) = (Vec::new(), Vec::new());
        for cell in 0..10u16 {
            for _ in 0..=cell {
                x.push(8 * cell + 3);
                y.push(5);
            }
        }
        let mut dense = Vec::new();
        DenseGrid::default().mask(&x, &y, 3, 0.3, &mut dense);
        let dense_cells: Vec<u16> = x.iter().zip(&dense).filter(|(_, d)| **d).map(|(x, _)| x / 8).collect();
        assert_eq!(dense_cells.first(), Some(&2), "cells of 1 and 2 events are sparse");
        assert_eq!(dense_cells.len(), (3..=10).sum::<usize>());
        // Far-flung events have their occupied cells renumbered instead of a grid: the same answer.
        x.push(u16::MAX);
        y.push(u16::MAX);
        DenseGrid::default().mask(&x, &y, 3, 0.3, &mut dense);
        assert_eq!(dense.iter().filter(|d| **d).count(), (3..=10).sum::<usize>());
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
        // Two blobs of pixels, the 5 x 5 squares about (10, 10) and (50, 20).
        let square = |cx: u16, cy: u16| (0..25).map(move |i| (cx - 2 + i % 5, cy - 2 + i / 5));
        let (x, y): (Vec<u16>, Vec<u16>) = square(10, 10).chain(square(50, 20)).unzip();
        let pts: Vec<[f32; 2]> = x.iter().zip(&y).map(|(&a, &b)| [a as f32, b as f32]).collect();
        let mut labels = Vec::new();
        let c = lloyd(&x, &y, &farthest_point_init(&pts, 2), 20, &mut labels);
        let mut sorted = c.clone();
        sorted.sort_by(|a, b| a[0].total_cmp(&b[0]));
        assert_eq!(sorted, [[10.0, 10.0], [50.0, 20.0]], "each blob's mean");
        // Warm start from swapped centres keeps that order.
        let swapped = vec![c[1], c[0]];
        let again = lloyd(&x, &y, &swapped, 20, &mut labels);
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

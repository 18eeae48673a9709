//! Structure-aware batch downsampling (paper section 3.3.2, density importance sampling):
//! each event's local density is the number of events in its neighbourhood of `radius_px`
//! and `radius_us` — counted, in linear time, over the 3x3x3 block of grid cells of that size
//! around it (a box rather than a ball: our approximation) — and events are then drawn
//! without replacement with probability proportional to density until `target` remain. Drawing uses a seeded generator (splitmix64) and an exponential-key
//! (Efraimidis-Spirakis) weighted sample, so the subset is deterministic for a seed.

use eventpro_events::with_avx2;

/// Cells of a neighbourhood grid (a batch's every time cell, or one time plane of it) beyond
/// which counting falls back to a hash map.
const DENSE_GRID_MAX_CELLS: usize = 1 << 21;

/// `v.floor() as i64` without the libm call `floorf` is on targets without SSE4.1.
#[inline]
pub(crate) fn floor(v: f32) -> i64 {
    let t = v as i64;
    t - i64::from((t as f32) > v)
}

/// [`floor`] for a `v` whose floor lies within an i32 (a conversion that vectorises).
#[inline(always)]
fn floor_i32(v: f32) -> i32 {
    let t = v as i32;
    t - i32::from((t as f32) > v)
}

/// Each event's count of events in the 3x3x3 block of grid cells around its own: by
/// separable box sums when the grid of every cell is not much larger than the events, else
/// plane by plane for events in time order, else by 27 lookups in that grid, or in a hash map
/// when it is too large (the same counts every way).
fn densities<T: Copy + Into<f32>>(x: &[T], y: &[T], t_us: &[i64], radius_px: f32, radius_us: i64) -> Vec<u32> {
    let n = x.len();
    if n == 0 {
        return Vec::new();
    }
    // Cells are monotonic in each coordinate: the extreme cells are the extremes' cells.
    let (mut lo, mut hi) = ([f32::INFINITY; 2], [f32::NEG_INFINITY; 2]);
    let (mut t_lo, mut t_hi) = (i64::MAX, i64::MIN);
    for ((&x, &y), &t) in x.iter().zip(y).zip(t_us) {
        let (x, y) = (x.into(), y.into());
        lo = [lo[0].min(x), lo[1].min(y)];
        hi = [hi[0].max(x), hi[1].max(y)];
        (t_lo, t_hi) = (t_lo.min(t), t_hi.max(t));
    }
    let (inv, ru) = (1.0 / radius_px, radius_us.max(1));
    let lo_cell = [floor(lo[0] * inv), floor(lo[1] * inv), t_lo.div_euclid(ru)];
    let hi_cell = [floor(hi[0] * inv), floor(hi[1] * inv), t_hi.div_euclid(ru)];
    // A one-cell margin on every side lets the lookups skip bounds checks.
    let dims = [0, 1, 2].map(|a| hi_cell[a] - lo_cell[a] + 3);
    let plane = dims[..2].iter().try_fold(1usize, |v, &d| v.checked_mul(usize::try_from(d).ok()?));
    let volume = plane.and_then(|p| p.checked_mul(usize::try_from(dims[2]).ok()?));
    let separable = volume.is_some_and(|v| v <= SEPARABLE_CELLS_PER_EVENT * n);
    let (sx, base) = (dims[0] as usize, [1 - lo_cell[0], 1 - lo_cell[1], 1 - lo_cell[2]]);
    // A cell's index in its (x, y) plane, margins included.
    let in_plane = |c: [i64; 3]| (c[0] + base[0]) as usize + (c[1] + base[1]) as usize * sx;
    // A plane within the grid's budget (a few events spread over a wide area go to the hash
    // map rather than a large zeroed plane), its cells within half an i32's range: there
    // the floors are the same in 32 bits as in 64, by a conversion that vectorises.
    let in_i32 = |c: i64| c.unsigned_abs() < 1 << 30;
    if let Some(plane) = plane.filter(|&p| !separable && p <= DENSE_GRID_MAX_CELLS.max(4 * n))
        && t_us.is_sorted()
        && lo_cell[..2].iter().chain(&hi_cell[..2]).all(|&c| in_i32(c))
    {
        let (bx, by, sx32) = (base[0] as i32, base[1] as i32, sx as u32);
        let xy: Vec<u32> = x
            .iter()
            .zip(y)
            .map(|(&x, &y)| (floor_i32(x.into() * inv) + bx) as u32 + (floor_i32(y.into() * inv) + by) as u32 * sx32)
            .collect();
        return densities_by_planes(&xy, &time_runs(t_us, ru), plane, sx);
    }
    let Some(volume) = volume.filter(|&v| v <= DENSE_GRID_MAX_CELLS.max(4 * n)) else {
        return densities_by_map(&cells(x, y, t_us, radius_px, radius_us));
    };
    let sy = sx * dims[1] as usize;
    let index: Vec<u32> =
        cells_iter(x, y, t_us, radius_px, radius_us).map(|c| (in_plane(c) + (c[2] + base[2]) as usize * sy) as u32).collect();
    let mut grid = vec![0u32; volume];
    for &i in &index {
        grid[i as usize] += 1;
    }
    if separable {
        // Box sums by three separable passes (9 reads per cell), then one read per event.
        // Each row, plane and the volume begin and end in margin cells, so the neighbours a
        // pass reads across a row's end hold zero.
        let mut src = vec![0u32; volume];
        for stride in [1, sx, sy] {
            std::mem::swap(&mut src, &mut grid);
            for i in stride..volume - stride {
                grid[i] = src[i - stride] + src[i] + src[i + stride];
            }
        }
        return index.iter().map(|&i| grid[i as usize]).collect();
    }
    index
        .iter()
        .map(|&centre| {
            let centre = centre as usize;
            let mut d = 0;
            for dt in [centre - sy, centre, centre + sy] {
                for row in [dt - sx, dt, dt + sx] {
                    d += grid[row - 1] + grid[row] + grid[row + 1];
                }
            }
            d
        })
        .collect()
}

/// Each event's grid cell `(x, y, t)` at cell sizes `radius_px` and `radius_us`.
fn cells<T: Copy + Into<f32>>(x: &[T], y: &[T], t_us: &[i64], radius_px: f32, radius_us: i64) -> Vec<[i64; 3]> {
    cells_iter(x, y, t_us, radius_px, radius_us).collect()
}

fn cells_iter<'a, T: Copy + Into<f32>>(
    x: &'a [T],
    y: &'a [T],
    t_us: &'a [i64],
    radius_px: f32,
    radius_us: i64,
) -> impl Iterator<Item = [i64; 3]> + 'a {
    let inv = 1.0 / radius_px;
    x.iter()
        .zip(y)
        .zip(time_cells(t_us, radius_us.max(1)))
        .map(move |((&x, &y), t_cell)| [floor(x.into() * inv), floor(y.into() * inv), t_cell])
}

/// Each time's cell `t.div_euclid(ru)`. Batches arrive in time order: the cell then advances
/// by comparison, without an integer division per event; out-of-order events take the
/// division.
fn time_cells(t_us: &[i64], ru: i64) -> impl Iterator<Item = i64> + '_ {
    let mut t_cell = t_us.first().map_or(0, |t| t.div_euclid(ru));
    let mut next = (t_cell + 1) * ru;
    t_us.iter().map(move |&t| {
        if t >= next || t < next - ru {
            t_cell = if t >= next && t < next + ru { t_cell + 1 } else { t.div_euclid(ru) };
            next = (t_cell + 1) * ru;
        }
        t_cell
    })
}

/// The runs of events (in time order) sharing a time cell of `ru`, as (start, end, time cell).
fn time_runs(t_us: &[i64], ru: i64) -> Vec<(usize, usize, i64)> {
    let mut runs = Vec::new();
    let mut start = 0;
    while let Some(&t) = t_us.get(start) {
        let cell = t.div_euclid(ru);
        // In time order the cell's events are a prefix of the rest (at least the first).
        let end = start + t_us[start..].partition_point(|&t| t.div_euclid(ru) == cell);
        runs.push((start, end, cell));
        start = end;
    }
    runs
}

/// [`densities`] for events in time order, plane by plane: each event's cell in the `plane`
/// cells of its (x, y) grid (rows `sx` apart, a margin of one cell all round), and the
/// `runs` of events sharing a time cell ([`time_runs`]). One plane holds the counts of the
/// time cells either side of the run being summed and its own, its events added as it comes
/// within one cell and taken out as it falls behind: 9 reads an event, where three planes
/// of counts (one per time cell) took 27, and a grid of every time a close rotor's 100 time
/// cells of a 200 x 200 plane (4 M cells: the hash map's 27 hashed lookups an event, or a
/// fresh 16 MB grid). The same counts.
fn densities_by_planes(xy: &[u32], runs: &[(usize, usize, i64)], plane: usize, sx: usize) -> Vec<u32> {
    let mut window = vec![0u32; plane];
    let mut density = vec![0u32; xy.len()];
    // Runs `behind..ahead` are counted in `window`.
    let (mut ahead, mut behind) = (0, 0);
    for &(start, end, t) in runs {
        while let Some(&(a, b, _)) = runs.get(ahead).filter(|run| run.2 <= t + 1) {
            for &i in &xy[a..b] {
                window[i as usize] += 1;
            }
            ahead += 1;
        }
        while let Some(&(a, b, _)) = runs.get(behind).filter(|run| run.2 < t - 1) {
            for &i in &xy[a..b] {
                window[i as usize] -= 1;
            }
            behind += 1;
        }
        for (d, &centre) in density[start..end].iter_mut().zip(&xy[start..end]) {
            let centre = centre as usize;
            for row in [centre - sx, centre, centre + sx] {
                *d += window[row - 1] + window[row] + window[row + 1];
            }
        }
    }
    density
}

/// [`densities`] for cells spread too far for a grid: counts in a hash map (27 lookups an
/// event, so hashed by [`CellHasher`], not the standard library's SipHash: the close-up's
/// batcher took 10-20 % less CPU, docs/decisions.md, session 22).
fn densities_by_map(cells: &[[i64; 3]]) -> Vec<u32> {
    let mut counts: std::collections::HashMap<[i64; 3], u32, std::hash::BuildHasherDefault<CellHasher>> =
        std::collections::HashMap::with_capacity_and_hasher(cells.len(), Default::default());
    for c in cells {
        *counts.entry(*c).or_insert(0) += 1;
    }
    cells
        .iter()
        .map(|c| {
            let mut d = 0;
            for dx in -1..=1 {
                for dy in -1..=1 {
                    for dt in -1..=1 {
                        d += counts.get(&[c[0] + dx, c[1] + dy, c[2] + dt]).copied().unwrap_or(0);
                    }
                }
            }
            d
        })
        .collect()
}

/// A multiply-rotate hash of a cell's coordinates, a word at a time (the keys are our own
/// events' cells, not adversarial input; the map's counts do not depend on the hash).
#[derive(Default)]
struct CellHasher(u64);

impl std::hash::Hasher for CellHasher {
    fn write(&mut self, bytes: &[u8]) {
        let mut words = bytes.chunks_exact(8);
        for w in &mut words {
            let mut word = [0u8; 8];
            word.copy_from_slice(w);
            self.write_u64(u64::from_le_bytes(word));
        }
        for &b in words.remainder() {
            self.write_u64(b as u64);
        }
    }

    fn write_u64(&mut self, v: u64) {
        self.0 = (self.0.rotate_left(5) ^ v).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
    }

    fn write_usize(&mut self, v: usize) {
        self.write_u64(v as u64);
    }

    fn finish(&self) -> u64 {
        self.0
    }
}

/// Grids up to this many cells per event take separable box sums (cheaper than 27 lookups
/// per event once the grid is not much larger than the event count).
const SEPARABLE_CELLS_PER_EVENT: usize = 3;

/// `ln(u)` for `u` in (0, 1] to ~1e-9 relative: exponent split, then `2 atanh(s)` with
/// `s = (m - 1) / (m + 1)`, `|s| <= 0.172` for a mantissa `m` in [0.707, 1.414). libm's
/// `log` cost a fifth of the sampler; a key's last digits do not change which events win.
#[inline(always)]
fn fast_ln(u: f64) -> f64 {
    let bits = u.to_bits();
    let mut e = ((bits >> 52) & 0x7ff) as i64 - 1023;
    let mut m = f64::from_bits((bits & 0x000f_ffff_ffff_ffff) | 0x3ff0_0000_0000_0000);
    if m > std::f64::consts::SQRT_2 {
        m *= 0.5;
        e += 1;
    }
    let s = (m - 1.0) / (m + 1.0);
    let s2 = s * s;
    let series = s * (2.0 + s2 * (2.0 / 3.0 + s2 * (2.0 / 5.0 + s2 * (2.0 / 7.0 + s2 * (2.0 / 9.0 + s2 * (2.0 / 11.0))))));
    e as f64 * std::f64::consts::LN_2 + series
}

/// The `i`-th draw of the sampler's generator (SplitMix64 from `seed`) as a uniform in (0, 1).
#[inline(always)]
fn uniform(seed: u64, i: usize) -> f64 {
    let mut z = seed.wrapping_add((i as u64).wrapping_add(1).wrapping_mul(0x9e37_79b9_7f4a_7c15));
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^= z >> 31;
    ((z >> 11) as f64 + 0.5) / (1u64 << 53) as f64
}

with_avx2! {
    /// Each event's key `ln(u) / density` (the log of `u^(1/w)`: the largest keys form a
    /// weighted sample without replacement) into `keys`, `u` the event's draw. Each draw is a
    /// function of its index, not of the one before, so the keys are computed four at a
    /// time with AVX2 where the CPU has it (the same operations, so the same bits).
    fn weighted_keys(density: &[u32], seed: u64, keys: &mut Vec<f64>) = weighted_keys_portable;
}

#[inline(always)]
fn weighted_keys_portable(density: &[u32], seed: u64, keys: &mut Vec<f64>) {
    // An indexed loop over slices: an iterator's `fold` is not inlined into the AVX2 copy.
    let n = density.len();
    keys.clear();
    keys.resize(n, 0.0);
    let (keys, density) = (&mut keys[..n], &density[..n]);
    for i in 0..n {
        keys[i] = fast_ln(uniform(seed, i)) / density[i].max(1) as f64;
    }
}

/// Indices (sorted) of the kept events. Coordinates in pixels (any float-convertible type).
pub fn density_sample<T: Copy + Into<f32>>(
    x: &[T],
    y: &[T],
    t_us: &[i64],
    radius_px: f32,
    radius_us: i64,
    target: usize,
    seed: u64,
) -> Vec<usize> {
    let n = x.len();
    if n <= target {
        return (0..n).collect();
    }
    let density = densities(x, y, t_us, radius_px, radius_us);
    let mut keys = Vec::with_capacity(n);
    weighted_keys(&density, seed, &mut keys);
    // The `target` largest keys: the least of their ranks, integers ordered as the keys'
    // reverse (`total_cmp`), are found by a selection on a copy, then taken in index order
    // (a selection of (key, index) pairs by a float comparison, then a sort of the indices,
    // cost twice as much). A tie at the threshold goes to the earlier events.
    let ranks: Vec<u64> = keys.iter().map(|&k| descending_rank(k)).collect();
    let mut order = ranks.clone();
    let threshold = *order.select_nth_unstable(target - 1).1;
    let at_threshold = target - ranks.iter().filter(|&&r| r < threshold).count();
    // Branch-free: which events win is a coin toss.
    let mut ties = 0;
    let mut kept = Vec::with_capacity(target);
    crate::compact::compact(&mut kept, n, |i| {
        let (below, tie) = (ranks[i] < threshold, ranks[i] == threshold);
        let take = below || (tie && ties < at_threshold);
        ties += usize::from(tie);
        (take, i)
    });
    kept
}

/// An integer that orders as `-k` under `f64::total_cmp`: the largest keys rank least.
#[inline]
fn descending_rank(k: f64) -> u64 {
    let bits = k.to_bits();
    // total_cmp's order as unsigned integers: negative floats flipped, positive ones above.
    let ascending = if bits >> 63 == 1 { !bits } else { bits | 1 << 63 };
    !ascending
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keeps_target_and_prefers_dense_events() {
        // 500 events in a tight cluster, 500 scattered.
        let (mut x, mut y, mut t) = (Vec::new(), Vec::new(), Vec::new());
        for i in 0..1000 {
            if i % 2 == 0 {
                x.push(10.0 + (i % 3) as f32);
                y.push(10.0);
            } else {
                x.push((i * 37 % 997) as f32);
                y.push((i * 91 % 983) as f32);
            }
            t.push(i as i64);
        }
        let kept = density_sample(&x, &y, &t, 3.0, 1000, 300, 7);
        assert_eq!(kept.len(), 300);
        let dense = kept.iter().filter(|&&i| i % 2 == 0).count();
        assert!(dense > 250, "{dense} of 300 from the dense half");
        assert_eq!(kept, density_sample(&x, &y, &t, 3.0, 1000, 300, 7), "deterministic");
    }

    #[test]
    fn dense_grid_and_hash_map_count_alike() {
        // Two clusters far apart in time force the hash-map path; each alone takes the grid.
        let (mut x, mut y, mut t) = (Vec::new(), Vec::new(), Vec::new());
        for i in 0..400i64 {
            x.push((i % 7) as f32 * 1.3);
            y.push((i % 5) as f32 * 0.9);
            t.push(if i < 200 { i * 10 } else { 1_000_000_000_000 + i * 10 });
        }
        let both = densities(&x, &y, &t, 2.0, 100);
        assert!(both.iter().all(|&d| d > 0));
        let first = densities(&x[..200], &y[..200], &t[..200], 2.0, 100);
        let second = densities(&x[200..], &y[200..], &t[200..], 2.0, 100);
        assert_eq!(both[..200], first[..]);
        assert_eq!(both[200..], second[..]);
        // Brute force on the grid path.
        for (i, &got) in first.iter().enumerate() {
            let c = |j: usize| ((x[j] / 2.0).floor() as i64, (y[j] / 2.0).floor() as i64, t[j].div_euclid(100));
            let expect = (0..200).filter(|&j| {
                let (a, b) = (c(i), c(j));
                (a.0 - b.0).abs() <= 1 && (a.1 - b.1).abs() <= 1 && (a.2 - b.2).abs() <= 1
            });
            assert_eq!(got, expect.count() as u32, "event {i}");
        }
    }

    /// Each event's count of events in the 3x3x3 block of cells around its own, by comparing
    /// every pair.
    fn brute_densities(x: &[f32], y: &[f32], t: &[i64], r: f32, ru: i64) -> Vec<u32> {
        let c = |j: usize| ((x[j] / r).floor() as i64, (y[j] / r).floor() as i64, t[j].div_euclid(ru));
        (0..x.len())
            .map(|i| {
                let a = c(i);
                (0..x.len())
                    .filter(|&j| {
                        let b = c(j);
                        (a.0 - b.0).abs() <= 1 && (a.1 - b.1).abs() <= 1 && (a.2 - b.2).abs() <= 1
                    })
                    .count() as u32
            })
            .collect()
    }

    #[test]
    fn plane_by_plane_counts_are_the_brute_force_counts() {
        // Time-ordered events over a span of many time cells (a 3D grid too big for the
        // separable sums), with gaps of one and of several time cells, negative coordinates
        // and times; then the same events out of order (the other paths).
        let (mut x, mut y, mut t) = (Vec::new(), Vec::new(), Vec::new());
        let mut now = -5_000i64;
        for i in 0..3000i64 {
            // A few cells wide, so that most events have neighbours in the planes either side.
            x.push(((i * 7) % 11) as f32 * 0.9 - 3.0);
            y.push(((i * 5) % 7) as f32 * 0.8 - 2.0);
            now += match i % 97 {
                0 => 450,
                50 => 1300,
                _ => (i * 31) % 7,
            };
            t.push(now);
        }
        for (r, ru) in [(2.0, 200), (0.5, 20), (3.0, 1)] {
            let want = brute_densities(&x, &y, &t, r, ru);
            assert!(want.iter().sum::<u32>() > 11 * x.len() as u32 / 10, "neighbours to count");
            assert_eq!(densities(&x, &y, &t, r, ru), want, "r {r}, ru {ru}");
        }
        let mut shuffled = t.clone();
        shuffled.swap(10, 2000);
        assert_eq!(densities(&x, &y, &shuffled, 2.0, 200), brute_densities(&x, &y, &shuffled, 2.0, 200));
        // Cells beyond an i32 (coordinates far from the origin) take the 64-bit lookups.
        let far: Vec<f32> = x.iter().map(|&v| v * 1e3 - 3e12).collect();
        assert_eq!(densities(&far, &y, &t, 2000.0, 200), brute_densities(&far, &y, &t, 2000.0, 200));
    }

    #[test]
    fn separable_box_sums_match_the_lookups_and_brute_force() {
        // Sparse events in a wide box take the 27 lookups; the same events packed densely
        // take separable sums. Both must equal a brute-force count; so must out-of-order times.
        let (mut x, mut y, mut t) = (Vec::new(), Vec::new(), Vec::new());
        for i in 0..3000i64 {
            x.push(((i * 7919) % 23) as f32 * 0.7);
            y.push(((i * 104_729) % 19) as f32 * 0.6);
            t.push((i * 13) % 4000 + if i % 11 == 0 { 50 } else { 0 });
        }
        for (r, ru) in [(2.0, 200), (0.5, 20)] {
            let cells = cells(&x, &y, &t, r, ru);
            let dims: usize = (0..3)
                .map(|a| (cells.iter().map(|c| c[a]).max().unwrap_or(0) - cells.iter().map(|c| c[a]).min().unwrap_or(0) + 3) as usize)
                .product();
            eprintln!("r {r} ru {ru}: {dims} cells for {} events", x.len());
            assert_eq!(densities(&x, &y, &t, r, ru), brute_densities(&x, &y, &t, r, ru), "r {r}, ru {ru}");
        }
        let mut sorted = t.clone();
        sorted.sort_unstable();
        assert_eq!(densities(&x, &y, &sorted, 2.0, 200), brute_densities(&x, &y, &sorted, 2.0, 200));
    }

    #[test]
    fn keys_are_the_sequential_generators_bit_for_bit() {
        // The generator as it was written, one state after another.
        let sequential = |density: &[u32], seed: u64| -> Vec<f64> {
            let mut state = seed;
            density
                .iter()
                .map(|&d| {
                    state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
                    let mut z = state;
                    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
                    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
                    z ^= z >> 31;
                    let u = ((z >> 11) as f64 + 0.5) / (1u64 << 53) as f64;
                    fast_ln(u) / d.max(1) as f64
                })
                .collect()
        };
        let density: Vec<u32> = (0..1003u32).map(|i| (i * 7919) % 97).collect();
        for seed in [0, 1, 7, u64::MAX, 0x9e37_79b9_7f4a_7c15u64.wrapping_neg()] {
            let want: Vec<u64> = sequential(&density, seed).iter().map(|k| k.to_bits()).collect();
            let (mut simd, mut portable) = (Vec::new(), Vec::new());
            weighted_keys(&density, seed, &mut simd);
            weighted_keys_portable(&density, seed, &mut portable);
            assert_eq!(simd.iter().map(|k| k.to_bits()).collect::<Vec<_>>(), want, "seed {seed}");
            assert_eq!(portable.iter().map(|k| k.to_bits()).collect::<Vec<_>>(), want, "seed {seed}");
        }
    }

    #[test]
    fn fast_ln_matches_libm() {
        for k in 1..100_000u64 {
            let u = k as f64 / 100_000.0;
            let (a, b) = (fast_ln(u), u.ln());
            assert!((a - b).abs() <= 1e-9 * b.abs().max(1e-3), "{u}: {a} vs {b}");
        }
        assert!((fast_ln(1.1e-16) - 1.1e-16f64.ln()).abs() < 1e-8);
    }
    #[test]
    fn ranks_order_as_the_keys_reversed() {
        let keys = [-3.5, -0.0, 0.0, 2.0, -1e-300, f64::NEG_INFINITY, 7.25, -7.25];
        for &a in &keys {
            for &b in &keys {
                assert_eq!(descending_rank(a).cmp(&descending_rank(b)), b.total_cmp(&a), "{a} vs {b}");
            }
        }
    }
    #[test]
    fn the_sample_is_the_target_largest_keys_in_index_order() {
        let (x, y): (Vec<f32>, Vec<f32>) = (0..3000).map(|i| ((i * 37 % 211) as f32, (i * 53 % 97) as f32)).unzip();
        let t: Vec<i64> = (0..3000).collect();
        for (target, seed) in [(1, 3), (700, 11), (2999, 5)] {
            let kept = density_sample(&x, &y, &t, 4.0, 500, target, seed);
            let mut keys = Vec::new();
            weighted_keys(&densities(&x, &y, &t, 4.0, 500), seed, &mut keys);
            let mut by_key: Vec<usize> = (0..keys.len()).collect();
            by_key.sort_by(|&a, &b| keys[b].total_cmp(&keys[a]));
            let mut want = by_key[..target].to_vec();
            want.sort_unstable();
            assert_eq!(kept, want, "target {target}");
        }
    }
}

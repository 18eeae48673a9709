//! Structure-aware batch downsampling (paper section 3.3.2, density importance sampling):
//! each event's local density is the number of events in its neighbourhood of `radius_px`
//! and `radius_us` — counted, in linear time, over the 3x3x3 block of grid cells of that size
//! around it (a box rather than a ball: our approximation) — and events are then drawn
//! without replacement with probability proportional to density until `target` remain. Drawing uses a seeded generator (splitmix64) and an exponential-key
//! (Efraimidis-Spirakis) weighted sample, so the subset is deterministic for a seed.

/// Cells of the neighbourhood grid beyond which counting falls back to a hash map.
const DENSE_GRID_MAX_CELLS: usize = 1 << 21;

/// `v.floor() as i64` without the libm call `floorf` is on targets without SSE4.1.
#[inline]
pub(crate) fn floor(v: f32) -> i64 {
    let t = v as i64;
    t - i64::from((t as f32) > v)
}

/// Each event's count of events in the 3x3x3 block of grid cells around its own.
fn densities(x: &[f32], y: &[f32], t_us: &[i64], radius_px: f32, radius_us: i64) -> Vec<u32> {
    let n = x.len();
    let cell = |i: usize| (floor(x[i] / radius_px), floor(y[i] / radius_px), t_us[i].div_euclid(radius_us.max(1)));
    let cells: Vec<(i64, i64, i64)> = (0..n).map(cell).collect();
    let lo = cells.iter().fold((i64::MAX, i64::MAX, i64::MAX), |m, c| (m.0.min(c.0), m.1.min(c.1), m.2.min(c.2)));
    let hi = cells.iter().fold((i64::MIN, i64::MIN, i64::MIN), |m, c| (m.0.max(c.0), m.1.max(c.1), m.2.max(c.2)));
    // A one-cell margin on every side lets the 27 lookups skip bounds checks.
    let dims = [hi.0 - lo.0 + 3, hi.1 - lo.1 + 3, hi.2 - lo.2 + 3];
    let volume = dims.iter().try_fold(1usize, |v, &d| v.checked_mul(usize::try_from(d).ok()?));
    match volume {
        Some(volume) if volume <= DENSE_GRID_MAX_CELLS.max(4 * n) => {
            let (sx, sy) = (dims[0] as usize, dims[0] as usize * dims[1] as usize);
            let index = |c: &(i64, i64, i64)| (c.0 - lo.0 + 1) as usize + (c.1 - lo.1 + 1) as usize * sx + (c.2 - lo.2 + 1) as usize * sy;
            let mut grid = vec![0u32; volume];
            for c in &cells {
                grid[index(c)] += 1;
            }
            cells
                .iter()
                .map(|c| {
                    let centre = index(c);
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
        _ => {
            let mut counts: std::collections::HashMap<(i64, i64, i64), u32> = std::collections::HashMap::with_capacity(n);
            for c in &cells {
                *counts.entry(*c).or_insert(0) += 1;
            }
            cells
                .iter()
                .map(|&(cx, cy, ct)| {
                    let mut d = 0;
                    for dx in -1..=1 {
                        for dy in -1..=1 {
                            for dt in -1..=1 {
                                d += counts.get(&(cx + dx, cy + dy, ct + dt)).copied().unwrap_or(0);
                            }
                        }
                    }
                    d
                })
                .collect()
        }
    }
}

/// Indices (sorted) of the kept events.
pub fn density_sample(x: &[f32], y: &[f32], t_us: &[i64], radius_px: f32, radius_us: i64, target: usize, seed: u64) -> Vec<usize> {
    let n = x.len();
    if n <= target {
        return (0..n).collect();
    }
    let density = densities(x, y, t_us, radius_px, radius_us);
    let mut state = seed;
    let mut keyed: Vec<(f64, usize)> = (0..n)
        .map(|i| {
            state = state.wrapping_add(0x9e37_79b9_7f4a_7c15);
            let mut z = state;
            z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
            z ^= z >> 31;
            let u = ((z >> 11) as f64 + 0.5) / (1u64 << 53) as f64;
            // Key u^(1/w): the largest keys form a weighted sample without replacement.
            (u.ln() / density[i].max(1) as f64, i)
        })
        .collect();
    keyed.select_nth_unstable_by(target - 1, |a, b| b.0.total_cmp(&a.0));
    let mut kept: Vec<usize> = keyed[..target].iter().map(|k| k.1).collect();
    kept.sort_unstable();
    kept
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
}

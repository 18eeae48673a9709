//! Structure-aware batch downsampling (paper section 3.3.2, density importance sampling):
//! each event's local density is the number of events in its neighbourhood of `radius_px`
//! and `radius_us` — counted, in linear time, over the 3x3x3 block of grid cells of that size
//! around it (a box rather than a ball: our approximation) — and events are then drawn
//! without replacement with probability proportional to density until `target` remain. Drawing uses a seeded generator (splitmix64) and an exponential-key
//! (Efraimidis-Spirakis) weighted sample, so the subset is deterministic for a seed.

/// Indices (sorted) of the kept events.
pub fn density_sample(x: &[f32], y: &[f32], t_us: &[i64], radius_px: f32, radius_us: i64, target: usize, seed: u64) -> Vec<usize> {
    let n = x.len();
    if n <= target {
        return (0..n).collect();
    }
    let cell = |i: usize| ((x[i] / radius_px).floor() as i64, (y[i] / radius_px).floor() as i64, t_us[i].div_euclid(radius_us.max(1)));
    let mut counts: std::collections::HashMap<(i64, i64, i64), u32> = std::collections::HashMap::with_capacity(n);
    for i in 0..n {
        *counts.entry(cell(i)).or_insert(0) += 1;
    }
    let density: Vec<u32> = (0..n)
        .map(|i| {
            let (cx, cy, ct) = cell(i);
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
        .collect();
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
}

//! A rotor's disc from its events (paper section 3.1.2, with our ellipse fit for oblique
//! views): the radius as a quantile of the events' distances to the centre, and the
//! ellipse (axis ratio, major-axis direction) from the area moments of the pixels that
//! fired lately near the centre.
//!
//! Why pixels and not events: once the blades have swept every angle, the pixels that fired
//! within a memory fill the projected disc whatever the event density, while the moments of
//! the events themselves carry the anisotropy of the few sectors the blades swept lately.

use eventpro_events::with_avx2;
use eventpro_events::{Disc, EventPacket, SensorSize};

/// When each pixel last fired, µs, for the ellipse fit.
#[derive(Clone, Debug, Default)]
pub struct FiringMemory {
    /// Per sensor row, [`ordered`] times (0 is `i64::MIN`, never); a row no event has fired
    /// in is empty. Rows are allocated as they first fire: a whole sensor's grid (1280 x 720,
    /// 7.4 MB) was cleared and zeroed at the first window, a fifth of a short run's CPU
    /// (perf: page clearing and the allocator's memset), though the rotors fire in a few rows.
    rows: Vec<Vec<u64>>,
    sensor: Option<SensorSize>,
}

/// `t` as a `u64` in the same order (`i64::MIN` is 0).
fn ordered(t: i64) -> u64 {
    (t as u64) ^ (1 << 63)
}

impl FiringMemory {
    /// Records the events' pixels as fired at their times.
    pub fn record(&mut self, e: &EventPacket, sensor: SensorSize) {
        let w = sensor.width as usize;
        if self.sensor != Some(sensor) {
            self.rows = vec![Vec::new(); sensor.height as usize];
            self.sensor = Some(sensor);
        }
        for ((&t, &x), &y) in e.t.iter().zip(&e.x).zip(&e.y) {
            let Some(row) = self.rows.get_mut(y as usize) else { continue };
            if row.is_empty() {
                *row = vec![0; w];
            }
            if let Some(p) = row.get_mut(x as usize) {
                *p = ordered(t);
            }
        }
    }

    /// Mean of (dx², dy², dx dy) over the pixels within `radius` of `c` that fired at or
    /// after `since` (`None` when none did).
    pub fn area_moments(&self, c: [f64; 2], radius: f64, since: i64) -> Option<[f64; 3]> {
        let sensor = self.sensor?;
        let (w, h) = (sensor.width as i64, sensor.height as i64);
        let (x0, x1) = (((c[0] - radius).floor() as i64).max(0), ((c[0] + radius).ceil() as i64).min(w - 1));
        let (y0, y1) = (((c[1] - radius).floor() as i64).max(0), ((c[1] + radius).ceil() as i64).min(h - 1));
        let r2 = radius * radius;
        let since = ordered(since);
        // Integer sums of the offsets from the pixel nearest the centre (exact, in any order,
        // so a row's pixels are counted branch-free), turned into moments about `c` at the
        // end: a test per pixel that fired or not mispredicted about as often as not.
        // The reference pixel is on the sensor whatever `c` is, so the offsets stay within the
        // sensor's size and the products within i128 (i64 could overflow on a huge sensor).
        let (xr, yr) = ((c[0].round() as i64).clamp(0, w - 1), (c[1].round() as i64).clamp(0, h - 1));
        let mut sums = OffsetSums::default();
        for y in y0..=y1 {
            let dy = y as f64 - c[1];
            let inside = |x: i64| (x as f64 - c[0]).powi(2) + dy * dy <= r2;
            // The row's chord, from a guess a pixel wider each side moved in to the exact
            // test (its pixels are an interval: the squared distance grows away from c).
            let Some(half) = (r2 - dy * dy >= 0.0).then(|| (r2 - dy * dy).sqrt()) else { continue };
            let (mut xa, mut xb) = (((c[0] - half).floor() as i64 - 1).max(x0), ((c[0] + half).ceil() as i64 + 1).min(x1));
            while xa <= xb && !inside(xa) {
                xa += 1;
            }
            while xb >= xa && !inside(xb) {
                xb -= 1;
            }
            if xa > xb {
                continue;
            }
            let Some(row) = self.rows[y as usize].get(xa as usize..=xb as usize) else { continue };
            let (n, sk, skk) = fired_sums(row, since);
            // `fired_sums` counts from the chord's start, so its sums are shifted by the
            // chord's offset: x - xr = (xa - xr) + k for the row's k-th pixel.
            let (base, iy) = ((xa - xr) as i128, (y - yr) as i128);
            let (n, sk, skk) = (n as i128, sk as i128, skk as i128);
            let sx = n * base + sk;
            sums.n += n;
            sums.sx += sx;
            sums.sxx += n * base * base + 2 * base * sk + skk;
            sums.sy += n * iy;
            sums.syy += n * iy * iy;
            sums.sxy += sx * iy;
        }
        sums.moments_about([c[0] - xr as f64, c[1] - yr as f64])
    }
}

/// Sums over pixels of their integer offsets `(ix, iy)` from a reference pixel: count, `Σix`,
/// `Σix²`, `Σiy`, `Σiy²`, `Σix iy`.
#[derive(Default)]
struct OffsetSums {
    n: i128,
    sx: i128,
    sxx: i128,
    sy: i128,
    syy: i128,
    sxy: i128,
}

impl OffsetSums {
    /// Mean of (dx², dy², dx dy) with `dx = ix - f[0]`, `dy = iy - f[1]`.
    fn moments_about(&self, f: [f64; 2]) -> Option<[f64; 3]> {
        let OffsetSums { n, sx, sxx, sy, syy, sxy } = *self;
        let (n, sx, sxx, sy, syy, sxy) = (n as f64, sx as f64, sxx as f64, sy as f64, syy as f64, sxy as f64);
        (n > 0.0).then(|| {
            [
                (sxx - 2.0 * f[0] * sx + n * f[0] * f[0]) / n,
                (syy - 2.0 * f[1] * sy + n * f[1] * f[1]) / n,
                (sxy - f[1] * sx - f[0] * sy + n * f[0] * f[1]) / n,
            ]
        })
    }
}

with_avx2! {
    /// Over the pixels of `row` that fired at or after `since`: their count, `Σk` and `Σk²`
    /// of their indices `k` in the row (AVX2 where the CPU has it; integers, so the same sums).
    fn fired_sums(row: &[u64], since: u64) -> (u64, u64, u64) = fired_sums_portable;
}

/// Pixels a step of [`fired_sums_portable`] takes, one per lane.
const FIRED_LANES: usize = 8;

#[inline(always)]
fn fired_sums_portable(row: &[u64], since: u64) -> (u64, u64, u64) {
    // Lane l holds the pixels k = l (mod 8): each lane's k and k² advance by additions,
    // (k + 8)² = k² + 16k + 64, and a fired pixel adds them through a mask. AVX2 has no
    // 64-bit multiply, and `fired * k * k` compiled to emulated ones (7.6 % of the
    // quadrotor's user time in this function). The times compare as signed integers: the
    // ordered times with the top bit flipped back.
    let since = (since ^ 1 << 63) as i64;
    let (mut n, mut sk, mut skk) = ([0u64; FIRED_LANES], [0u64; FIRED_LANES], [0u64; FIRED_LANES]);
    let mut k: [u64; FIRED_LANES] = std::array::from_fn(|l| l as u64);
    let mut kk: [u64; FIRED_LANES] = std::array::from_fn(|l| (l * l) as u64);
    let steps = row.chunks_exact(FIRED_LANES);
    let rest = steps.remainder();
    for step in steps {
        for l in 0..FIRED_LANES {
            let fired = 0u64.wrapping_sub(u64::from((step[l] ^ 1 << 63) as i64 >= since));
            n[l] += fired & 1;
            sk[l] += fired & k[l];
            skk[l] += fired & kk[l];
            kk[l] += 16 * k[l] + 64;
            k[l] += FIRED_LANES as u64;
        }
    }
    let (mut n, mut sk, mut skk) = (n.iter().sum::<u64>(), sk.iter().sum::<u64>(), skk.iter().sum::<u64>());
    let first = (row.len() - rest.len()) as u64;
    for (k, &t) in (first..).zip(rest) {
        let fired = u64::from((t ^ 1 << 63) as i64 >= since);
        n += fired;
        sk += fired * k;
        skk += fired * k * k;
    }
    (n, sk, skk)
}

/// The ellipse of a set of second moments (dx², dy², dx dy).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EllipseShape {
    /// Minor over major axis, in [0.05, 1] (cos of the view angle for a tilted circle).
    pub axis_ratio: f64,
    /// Direction of the major axis, rad.
    pub major_angle_rad: f64,
}

impl EllipseShape {
    pub fn of_moments(m: [f64; 3]) -> EllipseShape {
        let (a, b, c) = (m[0], m[1], m[2]);
        let mid = (a + b) / 2.0;
        let half = ((a - b) / 2.0).hypot(c);
        let (major, minor) = (mid + half, (mid - half).max(0.0));
        if major <= 0.0 {
            return EllipseShape { axis_ratio: 1.0, major_angle_rad: 0.0 };
        }
        EllipseShape { axis_ratio: (minor / major).sqrt().clamp(0.05, 1.0), major_angle_rad: 0.5 * (2.0 * c).atan2(a - b) }
    }

    /// The tilt as a vector, `(1 - axis_ratio) (cos 2φ, sin 2φ)` with φ the major axis's
    /// direction: two shapes are alike when these are close (a direction and its opposite
    /// are one, and any direction of a circle is).
    pub fn tilt(&self) -> [f64; 2] {
        let (sin, cos) = (2.0 * self.major_angle_rad).sin_cos();
        [(1.0 - self.axis_ratio) * cos, (1.0 - self.axis_ratio) * sin]
    }
}

/// The `q` quantile of the events' distances to the disc's centre in its rectified frame
/// (`None` without events). `keys` is scratch space, reused across calls.
pub fn quantile_radius(e: &EventPacket, disc: &Disc, q: f64, keys: &mut Vec<u64>) -> Option<f64> {
    let rectify = disc.rectifier();
    // Squared distances: the quantile of the squares is the square of the quantile, and
    // non-negative floats order as their bits do.
    keys.clear();
    keys.extend(e.x.iter().zip(&e.y).map(|(&x, &y)| {
        let (u, v) = rectify.apply(x as f64, y as f64);
        ((u - disc.cx).powi(2) + (v - disc.cy).powi(2)).to_bits()
    }));
    quantile_of_squares(keys, q)
}

/// The `q` quantile of the distances whose squares' bits `keys` holds (reordered), `None`
/// when empty.
pub fn quantile_of_squares(keys: &mut [u64], q: f64) -> Option<f64> {
    let rank = ((keys.len().checked_sub(1)?) as f64 * q).round() as usize;
    Some(f64::from_bits(*keys.select_nth_unstable(rank).1).sqrt())
}

/// The `q` quantile of the events' distances to `c` (`None` without events).
pub fn quantile_distance(e: &EventPacket, c: [f64; 2], q: f64, keys: &mut Vec<u64>) -> Option<f64> {
    quantile_radius(e, &Disc::circle(c[0], c[1], 0.0), q, keys)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// The sensor the shapes here are drawn on.
    const SENSOR_200: SensorSize = SensorSize { width: 200, height: 200 };

    pub(crate) fn packet(points: &[(u16, u16)], t: i64) -> EventPacket {
        let mut e = EventPacket::with_capacity(points.len());
        for &(x, y) in points {
            e.push(t, x, y, 1);
        }
        e
    }

    /// The pixels of `sensor` in the ellipse with semi-axes `a` (along `angle`) and `b`
    /// about `c`.
    pub(crate) fn filled_ellipse(c: [f64; 2], a: f64, b: f64, angle: f64, sensor: SensorSize) -> Vec<(u16, u16)> {
        let (s, co) = angle.sin_cos();
        let mut v = Vec::new();
        for y in 0..sensor.height as u16 {
            for x in 0..sensor.width as u16 {
                let (dx, dy) = (x as f64 - c[0], y as f64 - c[1]);
                let (u, w) = (dx * co + dy * s, -dx * s + dy * co);
                if (u / a).powi(2) + (w / b).powi(2) <= 1.0 {
                    v.push((x, y));
                }
            }
        }
        v
    }

    #[test]
    fn fired_sums_are_the_pixelwise_sums() {
        // Rows of every length up to a few lanes' worth, fired times on both sides of `since`
        // (times below zero too: the ordered times' top bit).
        for len in 0..70usize {
            let row: Vec<u64> = (0..len).map(|k| ordered(((k * 7919) % 23) as i64 - 11)).collect();
            for since in [-20i64, -11, -3, 0, 5, 11, 12] {
                let since = ordered(since);
                let fired = |k: usize| row[k] >= since;
                let want = (0..len).filter(|&k| fired(k)).fold((0, 0, 0), |(n, s, ss), k| (n + 1, s + k as u64, ss + (k * k) as u64));
                assert_eq!(fired_sums(&row, since), want, "len {len}");
                assert_eq!(fired_sums_portable(&row, since), want, "len {len}");
            }
        }
    }

    /// `area_moments` as a float sum over every pixel of the sensor.
    fn moments_by_pixel(m: &FiringMemory, c: [f64; 2], radius: f64, since: i64) -> Option<[f64; 3]> {
        let s = m.sensor?;
        let (mut sum, mut n) = ([0.0; 3], 0);
        for y in 0..s.height as i64 {
            for x in 0..s.width as i64 {
                let (dx, dy) = (x as f64 - c[0], y as f64 - c[1]);
                if dx * dx + dy * dy <= radius * radius && m.rows[y as usize].get(x as usize).is_some_and(|&t| t >= ordered(since)) {
                    (sum[0], sum[1], sum[2], n) = (sum[0] + dx * dx, sum[1] + dy * dy, sum[2] + dx * dy, n + 1);
                }
            }
        }
        (n > 0).then(|| sum.map(|v| v / n as f64))
    }

    #[test]
    fn area_moments_are_the_pixelwise_moments_about_off_grid_centres_and_cut_discs() {
        let sensor = SensorSize { width: 97, height: 61 };
        let mut memory = FiringMemory::default();
        // Pixels fire at scattered times: 0..1000 µs by a hash of the pixel.
        let mut e = EventPacket::default();
        for y in 0..61u16 {
            for x in 0..97u16 {
                let h = ((x as u64 * 2_654_435_761) ^ (y as u64 * 40_503)) % 1400;
                if h < 1000 {
                    e.push(h as i64, x, y, 1);
                }
            }
        }
        memory.record(&e, sensor);
        for (c, radius, since) in [([48.3, 30.7], 20.0, 500), ([3.2, 57.9], 15.5, 0), ([96.5, 0.5], 40.0, 900), ([50.0, 30.0], 0.7, 0)] {
            let (got, want) = (memory.area_moments(c, radius, since), moments_by_pixel(&memory, c, radius, since));
            let (got, want) = (got.expect("fired"), want.expect("fired"));
            for k in 0..3 {
                assert!((got[k] - want[k]).abs() <= 1e-9 * want[0].max(1.0), "{c:?} r {radius}: {got:?} vs {want:?}");
            }
        }
        assert!(memory.area_moments([48.3, 30.7], 20.0, 2000).is_none());
    }

    #[test]
    fn a_filled_tilted_ellipse_gives_its_ratio_and_direction() {
        let c = [100.0, 100.0];
        let mut memory = FiringMemory::default();
        memory.record(&packet(&filled_ellipse(c, 60.0, 30.0, 0.5, SENSOR_200), 1000), SENSOR_200);
        let shape = EllipseShape::of_moments(memory.area_moments(c, 70.0, 0).expect("fired"));
        assert!((shape.axis_ratio - 0.5).abs() < 0.01, "{shape:?}");
        assert!((shape.major_angle_rad - 0.5).abs() < 0.01, "{shape:?}");
        // Pixels that fired before `since` are forgotten; a pixel that never fired is older
        // than any time, negative ones included.
        assert!(memory.area_moments(c, 70.0, 1001).is_none());
        assert!(memory.area_moments([180.0, 180.0], 5.0, i64::MIN + 1).is_none());
        memory.record(&packet(&[(180, 180)], -5), SENSOR_200);
        assert!(memory.area_moments([180.0, 180.0], 0.5, -6).is_some());
        assert!(memory.area_moments([180.0, 180.0], 0.5, -4).is_none());
    }

    #[test]
    fn a_circle_has_ratio_one_and_its_radius_is_the_quantile() {
        let c = [100.0, 100.0];
        let e = packet(&filled_ellipse(c, 40.0, 40.0, 0.0, SENSOR_200), 0);
        let mut memory = FiringMemory::default();
        memory.record(&e, SENSOR_200);
        let shape = EllipseShape::of_moments(memory.area_moments(c, 50.0, 0).expect("fired"));
        assert!(shape.axis_ratio > 0.99, "{shape:?}");
        // A filled disc's median distance is R / sqrt(2).
        let median = quantile_distance(&e, c, 0.5, &mut Vec::new()).expect("events");
        assert!((median - 40.0 / 2f64.sqrt()).abs() < 0.5, "{median}");
        assert!(quantile_distance(&EventPacket::default(), c, 0.5, &mut Vec::new()).is_none());
    }

    #[test]
    fn the_rectified_radius_of_an_ellipse_is_its_major_semi_axis() {
        let c = [100.0, 100.0];
        let e = packet(&filled_ellipse(c, 60.0, 30.0, 0.5, SENSOR_200), 0);
        let disc = Disc { axis_ratio: 0.5, major_angle_rad: 0.5, ..Disc::circle(c[0], c[1], 0.0) };
        let r = quantile_radius(&e, &disc, 1.0, &mut Vec::new()).expect("events");
        assert!((r - 60.0).abs() < 1.5, "{r}");
    }
}

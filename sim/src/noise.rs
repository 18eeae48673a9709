//! Noise processes: background activity, hot pixels, light flicker and rain streaks.
//!
//! Rates follow the sensor's illumination: background activity and hot-pixel rates scale with
//! sqrt(1000/lux) (shot-noise dominated leak events rise as light falls), as do latency and
//! jitter. This square-root law is our modelling choice; the paper reports only that dim
//! light (L1, 10 lux) brings more noise.

use rand::Rng;
use rand_distr::{Distribution, Poisson};

use crate::config::Rain;
use crate::render::EventOut;

/// Draws a Poisson count; zero for a non-positive mean.
pub fn poisson(rng: &mut impl Rng, mean: f64) -> u64 {
    if mean <= 0.0 {
        return 0;
    }
    Poisson::new(mean).map(|d| d.sample(rng) as u64).unwrap_or(0)
}

/// Uniform background activity over the whole sensor.
pub fn background(rng: &mut impl Rng, width: u32, height: u32, rate_hz: f64, t0: f64, t1: f64, out: &mut impl EventOut) {
    let n = poisson(rng, width as f64 * height as f64 * rate_hz * (t1 - t0) * 1e-6);
    for _ in 0..n {
        let pix = rng.gen_range(0..width * height);
        out.push(rng.gen_range(t0..t1), pix, rng.r#gen::<bool>() as u8);
    }
}

/// Each hot pixel fires as a Poisson process of its own.
pub fn hot_pixels(rng: &mut impl Rng, hot: &[u32], rate_hz: f64, t0: f64, t1: f64, out: &mut impl EventOut) {
    let mean = rate_hz * (t1 - t0) * 1e-6;
    for &pix in hot {
        for _ in 0..poisson(rng, mean) {
            out.push(rng.gen_range(t0..t1), pix, rng.r#gen::<bool>() as u8);
        }
    }
}

/// A flickering light seen by some pixels: log intensity `A sin(2 pi f t)`; a pixel with
/// threshold offset `o` fires ON when it rises through `o + jC` and OFF when it falls.
pub struct Flicker {
    pub freq_hz: f64,
    pub amplitude: f64,
    /// (pixel, threshold, offset in [0, C)).
    pub pixels: Vec<(u32, f64, f64)>,
}

impl Flicker {
    pub fn events(&self, t0: f64, t1: f64, out: &mut impl EventOut) {
        if self.freq_hz <= 0.0 || self.amplitude <= 0.0 {
            return;
        }
        let period = 1e6 / self.freq_hz;
        let w = std::f64::consts::TAU / period;
        for &(pix, c, offset) in &self.pixels {
            let mut level = offset - (((offset + self.amplitude) / c).floor()) * c;
            while level < self.amplitude {
                if level > -self.amplitude {
                    // Rising crossing at phase asin(level/A), falling at pi - that.
                    let a = (level / self.amplitude).asin();
                    for (phase, p) in [(a, 1u8), (std::f64::consts::PI - a, 0u8)] {
                        let first = ((t0 - phase / w) / period).ceil();
                        let mut t = first * period + phase / w;
                        while t < t1 {
                            out.push(t, pix, p);
                            t += period;
                        }
                    }
                }
                level += c;
            }
        }
    }
}

/// A drop falling across the view: bright, `width` px wide, `length` px long.
#[derive(Clone, Debug)]
pub struct Streak {
    x: f64,
    y0: f64,
    /// px/us, downwards.
    vy: f64,
    t_start: f64,
    t_end: f64,
    width: u32,
    length: f64,
}

/// Streaks per second over the whole view, by intensity.
pub fn rain_rate(rain: Rain) -> f64 {
    match rain {
        Rain::None => 0.0,
        Rain::Slight => 100.0,
        Rain::Moderate => 500.0,
        Rain::Severe => 2000.0,
    }
}

/// Rain streaks alive over the view.
pub struct RainField {
    pub rate_per_s: f64,
    pub width: u32,
    pub height: u32,
    streaks: Vec<Streak>,
}

impl RainField {
    pub fn new(rain: Rain, width: u32, height: u32) -> RainField {
        RainField { rate_per_s: rain_rate(rain), width, height, streaks: Vec::new() }
    }

    /// Starts new streaks in `[t0, t1)` and emits the events of all live ones: each pixel row
    /// a drop enters fires ON, and OFF when its tail leaves.
    pub fn events(&mut self, rng: &mut impl Rng, t0: f64, t1: f64, out: &mut impl EventOut) {
        let (width, height) = (self.width, self.height);
        let streaks = &mut self.streaks;
        for _ in 0..poisson(rng, self.rate_per_s * (t1 - t0) * 1e-6) {
            let t_start = rng.gen_range(t0..t1);
            streaks.push(Streak {
                x: rng.gen_range(0.0..width as f64),
                y0: rng.gen_range(-40.0..height as f64),
                vy: rng.gen_range(0.005..0.03),
                t_start,
                t_end: t_start + rng.gen_range(5_000.0..20_000.0),
                width: rng.gen_range(1..=3),
                length: rng.gen_range(3.0..12.0),
            });
        }
        for s in streaks.iter() {
            let (a, b) = (t0.max(s.t_start), t1.min(s.t_end + s.length / s.vy));
            if a >= b {
                continue;
            }
            // Rows whose entry (ON) or exit (OFF) time falls in [a, b).
            for (delay, p) in [(0.0, 1u8), (s.length / s.vy, 0u8)] {
                let row_lo = (s.y0 + s.vy * (a - delay - s.t_start)).ceil().max(0.0);
                let row_hi = (s.y0 + s.vy * (b - delay - s.t_start).min(s.t_end - s.t_start)).min(height as f64 - 1.0);
                let mut row = row_lo;
                while row <= row_hi {
                    let t = s.t_start + (row - s.y0) / s.vy + delay;
                    if t >= a && t < b {
                        for dx in 0..s.width {
                            let x = s.x as u32 + dx;
                            if x < width {
                                out.push(t, row as u32 * width + x, p);
                            }
                        }
                    }
                    row += 1.0;
                }
            }
        }
        streaks.retain(|s| s.t_end + s.length / s.vy >= t1);
    }
}

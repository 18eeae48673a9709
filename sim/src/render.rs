//! Events from moving edges, computed analytically per pixel: no image is rendered.
//!
//! Rotor: a pixel at plane polar coordinates (r, theta) is covered by a blade when
//! `(theta - phi(t)) mod 2pi/n` lies within the blade half-width w(r). Its intensity ramps
//! linearly while an edge sweeps its footprint (phase width `dphi`); the k-th event fires when
//! the log intensity has changed by k thresholds, i.e. at fraction
//! `s_k = (exp(sign k C) - 1) / (c - 1)` of the sweep for a blade/background ratio `c`.
//! The sweep times come from inverting the phase table. Frame vibration shifts the pixel's
//! angle relative to the moving centre by `dtheta = kx du + ky dv` (first order), applied to
//! each event time through the local angular speed.
//!
//! Body: a pixel fires when the moving body ellipse's boundary crosses its centre (linear
//! motion within a chunk).

use crate::profile::ChunkPhase;
use crate::scene::Scene;

/// An event before sorting: time (us, fractional, before latency), pixel index, polarity.
#[derive(Clone, Copy, Debug)]
pub struct RawEvent {
    pub t: f64,
    pub pix: u32,
    pub p: u8,
}

/// A rotor pixel and what it needs per chunk.
#[derive(Clone, Debug)]
struct RotorPixel {
    pix: u32,
    /// Angle in the rotation sense (mirrored for direction -1), rad.
    theta: f64,
    half_width: f64,
    /// Phase a pixel footprint spans.
    dphi: f64,
    kx: f64,
    ky: f64,
    /// Events per edge crossing.
    n: u8,
    threshold: f32,
}

/// Per-rotor pixel geometry, rebuilt when the drone drifted by more than a quarter pixel.
#[derive(Clone, Debug)]
pub struct RotorRender {
    pixels: Vec<RotorPixel>,
    /// Displacement the geometry was built for.
    built_at: [f64; 2],
}

/// Sign-dependent sweep fractions of the events of one edge crossing.
fn fractions(n: u8, c: f64, threshold: f64, entering: bool, out: &mut [f64; 32]) -> usize {
    let sign = if c > 1.0 { 1.0 } else { -1.0 };
    let n = n.min(32) as usize;
    for (k, o) in out.iter_mut().enumerate().take(n) {
        let kc = (k + 1) as f64 * threshold;
        *o = if entering { ((sign * kc).exp() - 1.0) / (c - 1.0) } else { ((-sign * kc).exp() - 1.0) / (1.0 / c - 1.0) };
    }
    n
}

impl RotorRender {
    pub fn new(scene: &Scene, rotor: usize, displacement: [f64; 2], thresholds: &[f32]) -> RotorRender {
        let r = &scene.rotors[rotor];
        let [ax, ay] = scene.disc_axes();
        let cx = r.centre[0] + displacement[0];
        let cy = r.centre[1] + displacement[1];
        let dir = r.direction as f64;
        let c = scene.blade_contrast.abs();
        let mut pixels = Vec::new();
        let (x0, x1) = (((cx - ax - 1.0).floor().max(0.0)) as u32, ((cx + ax + 1.0).ceil().min(scene.width as f64 - 1.0)) as u32);
        let (y0, y1) = (((cy - ay - 1.0).floor().max(0.0)) as u32, ((cy + ay + 1.0).ceil().min(scene.height as f64 - 1.0)) as u32);
        if cx + ax < 0.0 || cy + ay < 0.0 || cx - ax > scene.width as f64 || cy - ay > scene.height as f64 {
            return RotorRender { pixels, built_at: displacement };
        }
        let sy = scene.scale * scene.cos_tilt;
        for y in y0..=y1 {
            for x in x0..=x1 {
                let du = x as f64 - cx;
                let dv = y as f64 - cy;
                let (px, py) = (du / scene.scale, dv / sy);
                let rm = px.hypot(py);
                if rm < scene.hub_radius_m.max(1e-9) || rm > scene.radius_m {
                    continue;
                }
                let theta = py.atan2(px);
                let (sin, cos) = theta.sin_cos();
                let pix = y * scene.width + x;
                let threshold = thresholds[pix as usize];
                let n = (c / threshold as f64).floor().min(32.0) as u8;
                if n == 0 {
                    continue;
                }
                // The pixel's extent across the radial edge, in plane metres, over the radius.
                let dphi = (sin.abs() / scene.scale + cos.abs() / sy) / rm;
                pixels.push(RotorPixel {
                    pix,
                    theta: dir * theta,
                    half_width: scene.half_width(rm),
                    dphi,
                    kx: sin / (rm * scene.scale),
                    ky: -cos / (rm * sy),
                    n,
                    threshold,
                });
            }
        }
        RotorRender { pixels, built_at: displacement }
    }

    pub fn built_at(&self) -> [f64; 2] {
        self.built_at
    }

    pub fn pixel_count(&self) -> usize {
        self.pixels.len()
    }

    /// Appends the events whose (undisplaced) phase falls in the chunk.
    pub fn events(&self, scene: &Scene, rotor: usize, cp: &ChunkPhase, out: &mut Vec<RawEvent>) {
        let r = &scene.rotors[rotor];
        let dir = r.direction as f64;
        let period = std::f64::consts::TAU / scene.blades as f64;
        let (phi0, phi1) = (cp.start(), cp.end());
        if phi1 <= phi0 {
            return;
        }
        let c = scene.blade_contrast.exp();
        // Entering a blade darkens the pixel when the blade is darker than the background.
        let enter_p = u8::from(c > 1.0);
        let mut fr = [0.0f64; 32];
        let vib = scene.vibration_px > 0.0;
        for px in &self.pixels {
            for (edge, entering) in [(px.theta - px.half_width, true), (px.theta + px.half_width, false)] {
                let base = edge - 0.5 * px.dphi;
                // Sweeps [base + m P, base + m P + dphi] meeting [phi0, phi1).
                let m0 = ((phi0 - base - px.dphi) / period).ceil();
                let m1 = ((phi1 - base) / period).floor();
                if m1 < m0 {
                    continue;
                }
                let n = fractions(px.n, c, px.threshold as f64, entering, &mut fr);
                let p = if entering { enter_p } else { 1 - enter_p };
                let mut m = m0;
                while m <= m1 {
                    let start = base + m * period;
                    for &f in &fr[..n] {
                        let phase = start + f * px.dphi;
                        if phase < phi0 || phase >= phi1 {
                            continue;
                        }
                        let Some(mut t) = cp.time_of(phase) else { continue };
                        if vib {
                            let d = scene.displacement(t);
                            let dtheta = dir * (px.kx * (d[0] - self.built_at[0]) + px.ky * (d[1] - self.built_at[1]));
                            let omega = r.speed.at(t) * 1e-6;
                            if omega > 0.0 {
                                t += (dtheta / omega).clamp(-MAX_SHIFT_US, MAX_SHIFT_US);
                            }
                        }
                        out.push(RawEvent { t, pix: px.pix, p });
                    }
                    m += 1.0;
                }
            }
        }
    }
}

/// Largest time shift the vibration correction may apply, us; the emitter holds events back
/// by this much so shifted events stay in time order.
pub const MAX_SHIFT_US: f64 = 200.0;

/// Body-edge events over `[t0, t1)` from the body's displacement at both ends.
pub fn body_events(scene: &Scene, thresholds: &[f32], t0: f64, t1: f64, out: &mut Vec<RawEvent>) {
    let Some(b) = &scene.body else { return };
    let d0 = scene.displacement(t0);
    let d1 = scene.displacement(t1);
    let moved = (d1[0] - d0[0]).hypot(d1[1] - d0[1]);
    if moved < 1e-9 {
        return;
    }
    let reach = moved + 1.0;
    let (cx0, cy0) = (b.centre[0] + d0[0], b.centre[1] + d0[1]);
    let (cx1, cy1) = (b.centre[0] + d1[0], b.centre[1] + d1[1]);
    let [a, bb] = b.axes;
    let xlo = ((cx0.min(cx1) - a - reach).floor().max(0.0)) as u32;
    let xhi = ((cx0.max(cx1) + a + reach).ceil().min(scene.width as f64 - 1.0)) as u32;
    let ylo = ((cy0.min(cy1) - bb - reach).floor().max(0.0)) as u32;
    let yhi = ((cy0.max(cy1) + bb + reach).ceil().min(scene.height as f64 - 1.0)) as u32;
    let level = |x: f64, y: f64, cx: f64, cy: f64| ((x - cx) / a).powi(2) + ((y - cy) / bb).powi(2) - 1.0;
    let c = b.contrast.abs();
    let darker = b.contrast < 0.0;
    for y in ylo..=yhi {
        for x in xlo..=xhi {
            let (fx, fy) = (x as f64, y as f64);
            let f0 = level(fx, fy, cx0, cy0);
            let f1 = level(fx, fy, cx1, cy1);
            if (f0 < 0.0) == (f1 < 0.0) {
                continue;
            }
            let entering = f0 >= 0.0;
            let t = t0 + (t1 - t0) * f0 / (f0 - f1);
            let pix = y * scene.width + x;
            let n = (c / thresholds[pix as usize] as f64).floor() as u32;
            // Entering a darker body gives OFF events.
            let p = u8::from(entering != darker);
            let dwell = (t1 - t0) / moved;
            for k in 0..n.min(32) {
                out.push(RawEvent { t: t + dwell * (k as f64 + 0.5) / n as f64, pix, p });
            }
        }
    }
}

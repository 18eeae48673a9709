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

use crate::flight_view::RotorGeometry;
use crate::profile::{ChunkMotion, ChunkPhase, ceil, floor};
use crate::scene::Scene;

/// Where generators put events: time (us, fractional, before latency), pixel index, polarity.
pub trait EventOut {
    fn push(&mut self, t: f64, pix: u32, p: u8);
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
    /// Sweep fractions of the events of an entering and an exiting crossing, in
    /// `RotorRender::fractions[offset..offset + n]` and `[offset + n..offset + 2n]`.
    offset: u32,
    n: u8,
}

/// Per-rotor pixel geometry, rebuilt when the drone drifted by more than a quarter pixel.
#[derive(Clone, Debug)]
pub struct RotorRender {
    fractions: Vec<f64>,
    /// Pixel edges sorted by `base_mod`.
    edges: Vec<Edge>,
    max_dphi: f64,
    /// Motion reference the geometry was built for.
    built_at: [f64; 2],
    geometry: Option<RotorGeometry>,
}

/// Sweep fractions of the events of one edge crossing for blade/background ratio `c`.
fn push_fractions(n: u8, c: f64, threshold: f64, entering: bool, out: &mut Vec<f64>) {
    let sign = if c > 1.0 { 1.0 } else { -1.0 };
    for k in 0..n as usize {
        let kc = (k + 1) as f64 * threshold;
        out.push(if entering { ((sign * kc).exp() - 1.0) / (c - 1.0) } else { ((-sign * kc).exp() - 1.0) / (1.0 / c - 1.0) });
    }
}

impl RotorRender {
    /// The rotor's pixels for the disc `geometry` (`None`: out of view, no events);
    /// `built_at` is the motion reference that [`RotorRender::events`] corrects against.
    pub fn new(scene: &Scene, rotor: usize, geometry: Option<RotorGeometry>, built_at: [f64; 2], thresholds: &[f32]) -> RotorRender {
        let empty = |geometry| RotorRender { fractions: Vec::new(), edges: Vec::new(), max_dphi: 0.0, built_at, geometry };
        let Some(g) = geometry else { return empty(None) };
        let r = &scene.rotors[rotor];
        let [ax, ay] = g.half_extent(scene.radius_m);
        let [cx, cy] = g.centre;
        let dir = r.direction as f64;
        let c = scene.blade_contrast.abs();
        let ratio = scene.blade_contrast.exp();
        let mut pixels = Vec::new();
        let mut fractions = Vec::new();
        if cx + ax < 0.0 || cy + ay < 0.0 || cx - ax > scene.width as f64 || cy - ay > scene.height as f64 {
            return empty(geometry);
        }
        let (x0, x1) = (((cx - ax - 1.0).floor().max(0.0)) as u32, ((cx + ax + 1.0).ceil().min(scene.width as f64 - 1.0)) as u32);
        let (y0, y1) = (((cy - ay - 1.0).floor().max(0.0)) as u32, ((cy + ay + 1.0).ceil().min(scene.height as f64 - 1.0)) as u32);
        let inv = g.inv;
        // Fixed scenes keep their exact arithmetic (same events as before flights existed).
        let diagonal = g.map[0][1] == 0.0 && g.map[1][0] == 0.0;
        for y in y0..=y1 {
            for x in x0..=x1 {
                let du = x as f64 - cx;
                let dv = y as f64 - cy;
                let (px, py) = if diagonal {
                    (du / g.map[0][0], dv / g.map[1][1])
                } else {
                    (inv[0][0] * du + inv[0][1] * dv, inv[1][0] * du + inv[1][1] * dv)
                };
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
                // How the pixel's angle changes across the image: its footprint spans
                // |dθ/du| + |dθ/dv| of phase, and a centre shift d moves it by -∇θ·d.
                let (dtheta_du, dtheta_dv) = if diagonal {
                    (-sin / (rm * g.map[0][0]), cos / (rm * g.map[1][1]))
                } else {
                    ((cos * inv[1][0] - sin * inv[0][0]) / rm, (cos * inv[1][1] - sin * inv[0][1]) / rm)
                };
                let dphi =
                    if diagonal { (sin.abs() / g.map[0][0] + cos.abs() / g.map[1][1]) / rm } else { dtheta_du.abs() + dtheta_dv.abs() };
                let offset = fractions.len() as u32;
                push_fractions(n, ratio, threshold as f64, true, &mut fractions);
                push_fractions(n, ratio, threshold as f64, false, &mut fractions);
                pixels.push(RotorPixel {
                    pix,
                    theta: dir * theta,
                    half_width: scene.half_width(rm),
                    dphi,
                    kx: -dtheta_du,
                    ky: -dtheta_dv,
                    offset,
                    n,
                });
            }
        }
        let period = std::f64::consts::TAU / scene.blades as f64;
        let mut edges: Vec<Edge> = Vec::with_capacity(2 * pixels.len());
        let mut max_dphi: f64 = 0.0;
        for px in &pixels {
            max_dphi = max_dphi.max(px.dphi);
            for (edge, entering) in [(px.theta - px.half_width, true), (px.theta + px.half_width, false)] {
                let offset = px.offset + if entering { 0 } else { px.n as u32 };
                let mut inline = [0.0f32; INLINE];
                for (k, v) in inline.iter_mut().enumerate().take((px.n as usize).min(INLINE)) {
                    *v = fractions[offset as usize + k] as f32;
                }
                edges.push(Edge {
                    base_mod: (edge - 0.5 * px.dphi).rem_euclid(period),
                    dphi: px.dphi,
                    kx: px.kx as f32,
                    ky: px.ky as f32,
                    pix: px.pix,
                    offset,
                    n: px.n,
                    inline,
                    // Entering a blade darkens the pixel when the blade is darker.
                    polarity: u8::from((scene.blade_contrast > 0.0) == entering),
                });
            }
        }
        edges.sort_by(|a, b| a.base_mod.total_cmp(&b.base_mod));
        RotorRender { fractions, edges, max_dphi, built_at, geometry }
    }

    /// The disc the pixels were built for.
    pub fn geometry(&self) -> Option<&RotorGeometry> {
        self.geometry.as_ref()
    }

    /// Appends the events whose (undisplaced) phase falls in the chunk.
    pub fn events(&self, scene: &Scene, rotor: usize, cp: &ChunkPhase, motion: &ChunkMotion, out: &mut impl EventOut) {
        let (phi0, phi1) = (cp.start(), cp.end());
        if phi1 <= phi0 || self.edges.is_empty() {
            return;
        }
        let period = std::f64::consts::TAU / scene.blades as f64;
        // Sweeps start at `base + m P` and last up to `max_dphi`: only edges whose base (mod P)
        // lies in [phi0 - max_dphi, phi1) mod P can fire in this chunk.
        let lo = phi0 - self.max_dphi;
        if phi1 - lo >= period {
            for e in &self.edges {
                self.edge_events(scene, rotor, cp, motion, e, out);
            }
            return;
        }
        let lo_mod = lo.rem_euclid(period);
        let hi_mod = lo_mod + (phi1 - lo);
        let first = self.edges.partition_point(|e| e.base_mod < lo_mod);
        let end = self.edges.partition_point(|e| e.base_mod < hi_mod.min(period));
        for e in &self.edges[first..end] {
            self.edge_events(scene, rotor, cp, motion, e, out);
        }
        if hi_mod > period {
            let wrap_end = self.edges.partition_point(|e| e.base_mod < hi_mod - period);
            for e in &self.edges[..wrap_end.min(first)] {
                self.edge_events(scene, rotor, cp, motion, e, out);
            }
        }
    }

    /// Events of one pixel edge whose sweeps fall in the chunk.
    #[inline]
    fn edge_events(&self, scene: &Scene, rotor: usize, cp: &ChunkPhase, motion: &ChunkMotion, e: &Edge, out: &mut impl EventOut) {
        let (phi0, phi1) = (cp.start(), cp.end());
        let period = std::f64::consts::TAU / scene.blades as f64;
        // Sweeps [base + m P, base + m P + dphi] meeting [phi0, phi1).
        let m0 = ceil((phi0 - e.base_mod - e.dphi) / period);
        let m1 = floor((phi1 - e.base_mod) / period);
        let n = e.n as usize;
        let moving = scene.vibration_px > 0.0 || scene.drift_px_s != [0.0, 0.0] || scene.flight.is_some();
        let dir = scene.rotors[rotor].direction as f64;
        let mut m = m0;
        while m <= m1 {
            let start = e.base_mod + m * period;
            for k in 0..n {
                let f = if k < INLINE { e.inline[k] as f64 } else { self.fractions[e.offset as usize + k] };
                let phase = start + f * e.dphi;
                if phase < phi0 || phase >= phi1 {
                    continue;
                }
                let Some((mut t, omega)) = cp.time_and_rate(phase) else { continue };
                if moving && omega > 0.0 {
                    let d = motion.at(t);
                    let dtheta = dir * (e.kx as f64 * (d[0] - self.built_at[0]) + e.ky as f64 * (d[1] - self.built_at[1]));
                    t += (dtheta / omega).clamp(-MAX_SHIFT_US, MAX_SHIFT_US);
                }
                out.push(t, e.pix, e.polarity);
            }
            m += 1.0;
        }
    }
}

/// One edge of one pixel: the phase (mod the blade period) at which its sweep starts, and
/// what its events need — stored together so the chunk loop streams through memory.
#[derive(Clone, Debug)]
struct Edge {
    base_mod: f64,
    dphi: f64,
    kx: f32,
    ky: f32,
    pix: u32,
    /// Sweep fractions in `RotorRender::fractions[offset..offset + n]`; the first
    /// [`INLINE`] also in `inline`, which the hot loop reads (no cache miss per event).
    offset: u32,
    n: u8,
    polarity: u8,
    inline: [f32; INLINE],
}

const INLINE: usize = 6;

/// Largest time shift the vibration correction may apply, us; the emitter holds events back
/// by this much so shifted events stay in time order.
pub const MAX_SHIFT_US: f64 = 200.0;

/// Body-edge events over `[t0, t1)`. A pixel's intensity follows the fraction of it the body
/// covers (from the signed distance of its centre to the moving ellipse, linear across one
/// pixel); it fires each time its log intensity has moved a threshold away from the level of
/// its last event (`reference`, NaN until first seen), at the time (linear within the chunk)
/// the level is crossed. Sub-pixel vibration thus fires only the pixels it changes enough.
pub fn body_events(scene: &Scene, thresholds: &[f32], reference: &mut [f32], t0: f64, t1: f64, out: &mut impl EventOut) {
    let Some(b) = &scene.body else { return };
    let d0 = scene.displacement(t0);
    let d1 = scene.displacement(t1);
    let (cx0, cy0) = (b.centre[0] + d0[0], b.centre[1] + d0[1]);
    let (cx1, cy1) = (b.centre[0] + d1[0], b.centre[1] + d1[1]);
    let [a, bb] = b.axes;
    if a < 0.5 || bb < 0.5 {
        return;
    }
    let xlo = ((cx0.min(cx1) - a - 2.0).floor().max(0.0)) as u32;
    let xhi = ((cx0.max(cx1) + a + 2.0).ceil().min(scene.width as f64 - 1.0)) as u32;
    let ylo = ((cy0.min(cy1) - bb - 2.0).floor().max(0.0)) as u32;
    let yhi = ((cy0.max(cy1) + bb + 2.0).ceil().min(scene.height as f64 - 1.0)) as u32;
    let k = b.contrast.exp() - 1.0;
    // Log intensity relative to the background for a pixel whose centre is at (x, y).
    let level = |x: f64, y: f64, cx: f64, cy: f64| {
        let (u, v) = ((x - cx) / a, (y - cy) / bb);
        let rho = u.hypot(v);
        // Signed distance to the ellipse along the radial direction, in pixels.
        let scale = if rho > 0.0 { ((u * a).powi(2) + (v * bb).powi(2)).sqrt() / rho } else { a.min(bb) };
        let dist = (rho - 1.0) * scale;
        let cover = (0.5 - dist).clamp(0.0, 1.0);
        (1.0 + cover * k).ln()
    };
    let moved = (cx1 - cx0).hypot(cy1 - cy0);
    // Pixels farther than this from the boundary (in units of the ellipse) are fully inside
    // or outside at both ends of the chunk; their level did not change.
    let band = (1.0 + moved) / a.min(bb);
    let (inner, outer) = ((1.0 - band).max(0.0).powi(2), (1.0 + band).powi(2));
    let full = (1.0 + k).ln() as f32;
    for y in ylo..=yhi {
        for x in xlo..=xhi {
            let (fx, fy) = (x as f64, y as f64);
            let pix = (y * scene.width + x) as usize;
            let rho2 = |cx: f64, cy: f64| ((fx - cx) / a).powi(2) + ((fy - cy) / bb).powi(2);
            let (r0, r1) = (rho2(cx0, cy0), rho2(cx1, cy1));
            if (r0 < inner && r1 < inner) || (r0 > outer && r1 > outer) {
                if reference[pix].is_nan() {
                    reference[pix] = if r1 < inner { full } else { 0.0 };
                }
                continue;
            }
            let l1 = level(fx, fy, cx1, cy1);
            let r = reference[pix];
            if r.is_nan() {
                reference[pix] = level(fx, fy, cx0, cy0) as f32;
            }
            let l0 = level(fx, fy, cx0, cy0);
            let c = thresholds[pix] as f64;
            let mut rf = reference[pix] as f64;
            while (l1 - rf).abs() >= c {
                let up = l1 > rf;
                let target = if up { rf + c } else { rf - c };
                let f = if (l1 - l0).abs() > 1e-12 { ((target - l0) / (l1 - l0)).clamp(0.0, 1.0) } else { 1.0 };
                out.push(t0 + f * (t1 - t0), pix as u32, u8::from(up));
                rf = target;
            }
            reference[pix] = rf as f32;
        }
    }
}

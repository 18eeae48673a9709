//! The simulator loop: fixed chunks of sensor time, each with its own seeded RNG, so the
//! events depend only on the seed and parameters — never on packet sizes or threads.
//!
//! Per chunk: edge events of every rotor and of the body, then noise; each event's time gets
//! the illumination-dependent latency and jitter; events wait in a buffer until no later
//! chunk can produce an earlier one (jitter is clipped at 6 sigma, vibration shifts at
//! [`MAX_SHIFT_US`]), then leave in time order (ties in generation order) through the per-pixel
//! refractory filter.

use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, StandardNormal};
use rand_pcg::Pcg64Mcg;

use eventpro_events::{EventPacket, SensorSize};

use crate::config::Resolved;
use crate::noise::{Flicker, RainField, background, hot_pixels};
use crate::profile::floor;
use crate::profile::{ChunkMotion, ChunkPhase};
use crate::render::{EventOut, MAX_SHIFT_US, RotorRender, body_events};
use crate::scene::Scene;

/// Sensor time simulated per step, us.
pub const CHUNK_US: i64 = 1000;

/// The simulator's ground truth is the shared record type.
pub type TruthSample = eventpro_events::PropellerTruth;

/// A pending event packed in one integer: `t << 23 | pixel << 1 | polarity` (t < 2^40 us,
/// pixels < 2^22).
type Key = u64;

fn key(t: i64, pix: u32, p: u8) -> Key {
    ((t.max(0) as u64) << 23) | ((pix as u64) << 1) | p as u64
}

pub struct Simulator {
    scene: Scene,
    seed: u64,
    end_us: i64,
    chunk: u64,
    t0: i64,
    thresholds: Vec<f32>,
    /// Log-intensity level of each pixel's last body event (NaN: not yet seen).
    body_reference: Vec<f32>,
    hot: Vec<u32>,
    hot_rate_hz: f64,
    flicker: Flicker,
    rain: RainField,
    renders: Vec<RotorRender>,
    phases: Vec<Option<ChunkPhase>>,
    pending: Vec<Key>,
    fresh: Vec<Key>,
    merged: Vec<Key>,
    /// Last event time of each pixel, us + 1 (0: never), 32 bits to stay cache-friendly.
    last_fire: Vec<u32>,
    refractory_us: i64,
    latency_us: f64,
    jitter_us: f64,
    ba_rate_hz: f64,
    truth_interval_us: i64,
    next_truth_us: i64,
}

/// splitmix64: independent seeds for chunks and purposes.
#[inline]
pub fn mix(seed: u64, salt: u64) -> u64 {
    let mut z = seed.wrapping_add(salt.wrapping_mul(0x9e37_79b9_7f4a_7c15));
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

const SALT_SCENE: u64 = 1;
const SALT_PIXELS: u64 = 2;
const SALT_CHUNK: u64 = 1 << 32;
const SALT_JITTER: u64 = 1 << 40;

/// Adds latency and clipped Gaussian jitter to each generated event and packs it for sorting.
struct Stamper<'a> {
    rng: Pcg64Mcg,
    latency: f64,
    sigma: f64,
    lo: f64,
    hi: f64,
    keys: &'a mut Vec<Key>,
}

impl EventOut for Stamper<'_> {
    #[inline]
    fn push(&mut self, t: f64, pix: u32, p: u8) {
        let jitter = if self.sigma > 0.0 {
            let z: f64 = StandardNormal.sample(&mut self.rng);
            (z * self.sigma).clamp(self.lo, self.hi)
        } else {
            0.0
        };
        self.keys.push(key(floor(t + self.latency + jitter) as i64, pix, p));
    }
}

impl Simulator {
    /// `Err` only when a watched flight cannot be flown (it diverged, or starts below the
    /// camera).
    pub fn new(r: Resolved, seed: u64) -> Result<Simulator, String> {
        let p = &r.p;
        let mut rng = Pcg64Mcg::seed_from_u64(mix(seed, SALT_SCENE));
        let scene = Scene::new(&r, &mut rng, seed)?;
        let n_pix = (p.camera.width * p.camera.height) as usize;
        let mut prng = Pcg64Mcg::seed_from_u64(mix(seed, SALT_PIXELS));
        let c = p.contrast_threshold;
        let thresholds: Vec<f32> = (0..n_pix)
            .map(|_| {
                let z: f64 = StandardNormal.sample(&mut prng);
                (c * (1.0 + p.threshold_mismatch * z).max(0.2)) as f32
            })
            .collect();
        let n_hot = (n_pix as f64 * p.hot_pixel_fraction).round() as usize;
        let mut hot: Vec<u32> = (0..n_hot).map(|_| prng.gen_range(0..n_pix as u32)).collect();
        hot.sort_unstable();
        hot.dedup();
        let flicker_pixels = if p.flicker_hz > 0.0 {
            let n = (n_pix as f64 * p.flicker_fraction).round() as usize;
            (0..n)
                .map(|_| {
                    let pix = prng.gen_range(0..n_pix as u32);
                    let c = thresholds[pix as usize] as f64;
                    (pix, c, prng.gen_range(0.0..c))
                })
                .collect()
        } else {
            Vec::new()
        };
        let light = (1000.0 / p.lux).sqrt();
        let renders = (0..scene.rotors.len()).map(|k| build_render(&scene, k, 0.0, &thresholds)).collect();
        Ok(Simulator {
            seed,
            end_us: (p.duration_s * 1e6).round() as i64,
            chunk: 0,
            t0: 0,
            hot,
            hot_rate_hz: p.hot_pixel_rate_hz * light,
            flicker: Flicker { freq_hz: p.flicker_hz, amplitude: p.flicker_amplitude, pixels: flicker_pixels },
            rain: RainField::new(p.rain, p.camera.width, p.camera.height),
            phases: vec![None; scene.rotors.len()],
            renders,
            pending: Vec::new(),
            fresh: Vec::new(),
            merged: Vec::new(),
            last_fire: vec![0; n_pix],
            refractory_us: p.refractory_us.round() as i64,
            latency_us: p.latency_us * light,
            jitter_us: p.jitter_us * light,
            ba_rate_hz: p.background_rate_hz * light,
            truth_interval_us: p.truth_interval_us,
            next_truth_us: 0,
            body_reference: vec![f32::NAN; n_pix],
            thresholds,
            scene,
        })
    }

    /// Warnings of the watched flight (saturation, a reference it could not follow).
    pub fn flight_warnings(&self) -> &[String] {
        self.scene.flight.as_ref().map_or(&[], |f| &f.warnings)
    }

    pub fn sensor(&self) -> SensorSize {
        SensorSize { width: self.scene.width, height: self.scene.height }
    }

    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    pub fn hot_pixel_count(&self) -> usize {
        self.hot.len()
    }

    pub fn finished(&self) -> bool {
        self.t0 >= self.end_us && self.pending.is_empty()
    }

    fn watermark(&self) -> i64 {
        if self.t0 >= self.end_us {
            return i64::MAX;
        }
        let early = self.latency_us.min(6.0 * self.jitter_us);
        (self.t0 as f64 + self.latency_us - early - MAX_SHIFT_US).floor() as i64 - 1
    }

    /// Simulates the next chunk; appends the events now final (time-ordered) to `events` and
    /// the chunk's ground truth to `truth`. Returns false once everything was released.
    pub fn step(&mut self, events: &mut EventPacket, truth: &mut Vec<TruthSample>) -> bool {
        if self.finished() {
            return false;
        }
        if self.t0 < self.end_us {
            self.simulate_chunk(truth);
            // The held-back events are sorted: sort the new ones and merge the two runs.
            bucket_sort(&mut self.fresh, &mut self.merged);
            merge(&self.pending, &self.fresh, &mut self.merged);
            std::mem::swap(&mut self.pending, &mut self.merged);
            self.fresh.clear();
        }
        let watermark = self.watermark();
        let release = self.pending.partition_point(|&k| ((k >> 23) as i64) < watermark);
        let w = self.scene.width;
        events.t.reserve(release);
        events.x.reserve(release);
        events.y.reserve(release);
        events.p.reserve(release);
        for &k in &self.pending[..release] {
            let (t, pix, p) = ((k >> 23) as i64, ((k >> 1) & 0x3F_FFFF) as u32, (k & 1) as u8);
            let last = &mut self.last_fire[pix as usize];
            if *last != 0 && t - (*last as i64 - 1) < self.refractory_us {
                continue;
            }
            *last = (t + 1).min(u32::MAX as i64) as u32;
            events.push(t, (pix % w) as u16, (pix / w) as u16, p);
        }
        self.pending.drain(..release);
        true
    }

    fn simulate_chunk(&mut self, truth: &mut Vec<TruthSample>) {
        let t0 = self.t0;
        let t1 = (t0 + CHUNK_US).min(self.end_us);
        let (f0, f1) = (t0 as f64, t1 as f64);
        let mut rng = Pcg64Mcg::seed_from_u64(mix(self.seed, SALT_CHUNK + self.chunk));
        let (lat, sigma) = (self.latency_us, self.jitter_us);
        let mut out = Stamper {
            rng: Pcg64Mcg::seed_from_u64(mix(self.seed, SALT_JITTER + self.chunk)),
            latency: lat,
            sigma,
            lo: -lat.min(6.0 * sigma),
            hi: 6.0 * sigma,
            keys: &mut self.fresh,
        };
        let shared = self.scene.flight.is_none().then(|| ChunkMotion::new(|t| self.scene.displacement(t), t0, t1 - t0));
        for k in 0..self.scene.rotors.len() {
            let now = self.scene.rotor_geometry(k, f0);
            let stale = match (self.renders[k].geometry(), &now) {
                (Some(built), Some(g)) => built.moved(g, self.scene.radius_m) > REBUILD_PX,
                (None, None) => false,
                _ => true,
            };
            if stale {
                self.renders[k] = build_render(&self.scene, k, f0, &self.thresholds);
            }
            let own;
            let motion = match &shared {
                Some(m) => m,
                None => {
                    own = ChunkMotion::new(|t| self.scene.rotor_centre(k, t), t0, t1 - t0);
                    &own
                }
            };
            let speed = &self.scene.rotors[k].speed;
            let cp = match &self.phases[k] {
                Some(prev) => prev.next(speed, t1 - t0),
                None => ChunkPhase::new(speed, t0, t1 - t0, self.scene.rotors[k].phase0),
            };
            self.renders[k].events(&self.scene, k, &cp, motion, &mut out);
            self.phases[k] = Some(cp);
        }
        // Truth at every interval boundary in the chunk, all propellers.
        while self.next_truth_us < t1 {
            let t = self.next_truth_us;
            let v = self.scene.vibration(t as f64);
            for (k, rotor) in self.scene.rotors.iter().enumerate() {
                let phase = self.phases[k].as_ref().map_or(0.0, |cp| cp.at(t as f64));
                let g = self.scene.rotor_geometry(k, t as f64);
                let [ax, ay] = g.map_or([f64::NAN; 2], |g| g.semi_axes(self.scene.radius_m));
                let [cx, cy] = g.map_or([f64::NAN; 2], |g| g.centre);
                truth.push(TruthSample {
                    propeller: rotor.index,
                    t_us: t,
                    rpm: self.scene.rpm_at(k, t as f64),
                    phase_rad: (rotor.direction as f64 * phase).rem_euclid(std::f64::consts::TAU),
                    cx: cx + v[0],
                    cy: cy + v[1],
                    radius_px: ax,
                    radius_minor_px: ay,
                    blades: self.scene.blades,
                    direction: rotor.direction,
                });
            }
            self.next_truth_us += self.truth_interval_us;
        }
        body_events(&self.scene, &self.thresholds, &mut self.body_reference, f0, f1, &mut out);
        background(&mut rng, self.scene.width, self.scene.height, self.ba_rate_hz, f0, f1, &mut out);
        hot_pixels(&mut rng, &self.hot, self.hot_rate_hz, f0, f1, &mut out);
        self.flicker.events(f0, f1, &mut out);
        self.rain.events(&mut rng, f0, f1, &mut out);
        self.t0 = t1;
        self.chunk += 1;
    }
}

/// Sorts keys by time, stably (events of one microsecond keep their generation order, which
/// is deterministic), counting them into one bucket per microsecond: linear in the events of
/// a chunk, which span a few thousand microseconds.
fn bucket_sort(keys: &mut Vec<Key>, scratch: &mut Vec<Key>) {
    let (Some(&lo), Some(&hi)) = (keys.iter().min(), keys.iter().max()) else { return };
    let (t_lo, t_hi) = ((lo >> 23) as usize, (hi >> 23) as usize);
    let span = t_hi - t_lo + 1;
    if span > 4 * keys.len() + 65_536 {
        keys.sort_by_key(|k| k >> 23);
        return;
    }
    let mut start = vec![0usize; span + 1];
    for &k in keys.iter() {
        start[(k >> 23) as usize - t_lo + 1] += 1;
    }
    for i in 1..=span {
        start[i] += start[i - 1];
    }
    scratch.clear();
    scratch.resize(keys.len(), 0);
    let mut fill = start.clone();
    for &k in keys.iter() {
        let b = (k >> 23) as usize - t_lo;
        scratch[fill[b]] = k;
        fill[b] += 1;
    }
    std::mem::swap(keys, scratch);
}

/// Merges two time-sorted runs into `out`, `a` first at equal times.
fn merge(a: &[Key], b: &[Key], out: &mut Vec<Key>) {
    out.clear();
    out.reserve(a.len() + b.len());
    let (mut i, mut j) = (0, 0);
    while i < a.len() && j < b.len() {
        if a[i] >> 23 <= b[j] >> 23 {
            out.push(a[i]);
            i += 1;
        } else {
            out.push(b[j]);
            j += 1;
        }
    }
    out.extend_from_slice(&a[i..]);
    out.extend_from_slice(&b[j..]);
}

/// Rotor pixels are rebuilt when any point of the disc moved more than this since they were
/// built, px; the renderer corrects smaller motions of the centre to first order.
const REBUILD_PX: f64 = 0.25;

/// Rotor `k`'s pixels for its disc at `t_us`, referenced to the motion the renderer corrects:
/// the drift (fixed scenes) or the rotor's own centre (flights).
fn build_render(scene: &Scene, k: usize, t_us: f64, thresholds: &[f32]) -> RotorRender {
    let g = scene.rotor_geometry(k, t_us);
    let built_at = match (&scene.flight, &g) {
        (Some(_), Some(g)) => g.centre,
        _ => scene.drift(t_us),
    };
    RotorRender::new(scene, k, g, built_at, thresholds)
}

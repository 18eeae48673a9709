//! Known-answer tests of the estimator on simulated propellers.

use eventpro_events::{EventPacket, PropellerTruth};
use eventpro_sim::{SceneKind, SimParams, Simulator};

use crate::cmax::{Batch, CmaxParams, Direction, GlobalSearch, Objective, Voting, WarpImage, estimate, objective};

fn simulate(f: impl FnOnce(&mut SimParams), seed: u64) -> (EventPacket, Vec<PropellerTruth>) {
    let mut p = SimParams::defaults().expect("defaults");
    p.duration_s = 0.05;
    f(&mut p);
    let mut sim = Simulator::new(p.resolved(|x| x.to_path_buf()).expect("valid"), seed).expect("simulator");
    let (mut ev, mut truth) = (EventPacket::default(), Vec::new());
    while sim.step(&mut ev, &mut truth) {}
    (ev, truth)
}

struct Owned {
    x: Vec<f32>,
    y: Vec<f32>,
    t: Vec<f32>,
}

impl Owned {
    /// An even subset of at most `n` of the events (every `len / n`-th, rounded up).
    fn thinned(&self, n: usize) -> Owned {
        let stride = self.x.len().div_ceil(n);
        let every = |v: &[f32]| v.iter().step_by(stride).copied().collect();
        Owned { x: every(&self.x), y: every(&self.y), t: every(&self.t) }
    }

    /// These events as a batch about `truth`'s disc.
    fn batch(&self, truth: &PropellerTruth) -> Batch<'_> {
        Batch { x: &self.x, y: &self.y, t_s: &self.t, cx: truth.cx, cy: truth.cy, radius: truth.radius_px }
    }
}

/// Events of `[t0, t0 + len)` inside propeller `k`'s disc, times relative to the middle.
fn batch_of(ev: &EventPacket, truth: &PropellerTruth, t0: i64, len: i64) -> Owned {
    let mid = t0 as f64 + len as f64 / 2.0;
    let mut o = Owned { x: Vec::new(), y: Vec::new(), t: Vec::new() };
    for i in 0..ev.len() {
        let (x, y) = (ev.x[i] as f64, ev.y[i] as f64);
        if ev.t[i] >= t0 && ev.t[i] < t0 + len && (x - truth.cx).hypot(y - truth.cy) <= truth.radius_px {
            o.x.push(x as f32);
            o.y.push(y as f32);
            o.t.push(((ev.t[i] as f64 - mid) * 1e-6) as f32);
        }
    }
    o
}

fn run(o: &Owned, truth: &PropellerTruth, p: &CmaxParams, prior: Option<f64>) -> crate::Estimate {
    estimate(&o.batch(truth), p, prior, &mut WarpImage::default()).expect("estimate")
}

/// Microseconds for a sixth of a turn at `rpm`.
fn sixth_turn_us(rpm: f64) -> i64 {
    (1e6 * 60.0 / rpm / 6.0) as i64
}

#[test]
fn indoor_testbed_speed_within_a_tenth_of_a_percent() {
    for rpm in [1500.0, 3000.0, 8000.0] {
        let (ev, truth) = simulate(|p| p.rpm = rpm, 1);
        let o = batch_of(&ev, &truth[0], 10_000, sixth_turn_us(rpm));
        let e = run(&o, &truth[0], &CmaxParams::default(), None);
        let err = (e.rpm - rpm).abs() / rpm;
        assert!(err < 1e-3, "{rpm} RPM: estimated {:.2} ({:.3} %) from {} events", e.rpm, err * 100.0, o.x.len());
        assert_eq!(e.direction, 1);
    }
}

#[test]
fn spin_direction_is_found() {
    let (ev, truth) = simulate(|p| p.direction = -1, 2);
    let e = run(&batch_of(&ev, &truth[0], 12_000, 2_000), &truth[0], &CmaxParams::default(), None);
    assert_eq!(e.direction, -1);
    assert!((e.rpm - 3000.0).abs() < 3.0, "{}", e.rpm);
    // Told the wrong direction, it cannot find the speed there: the scan is one-sided, and
    // the best it finds on that side scores below the true rotation.
    let p = CmaxParams { direction: Direction::Positive, ..CmaxParams::default() };
    let wrong = run(&batch_of(&ev, &truth[0], 12_000, 2_000), &truth[0], &p, None);
    assert_eq!(wrong.direction, 1);
    assert!((wrong.rpm - 3000.0).abs() > 30.0, "found {} RPM the wrong way round", wrong.rpm);
    assert!(wrong.objective < e.objective, "{} vs {}", wrong.objective, e.objective);
}

/// Propeller `k`'s truth nearest to `t_us` (the drone's centres vibrate).
fn truth_at(truth: &[PropellerTruth], k: u32, t_us: i64) -> &PropellerTruth {
    truth.iter().filter(|t| t.propeller == k).min_by_key(|t| (t.t_us - t_us).abs()).expect("truth")
}

#[test]
fn drone_rotor_at_ten_metres_and_tracking_prior() {
    let (ev, truth) = simulate(
        |p| {
            p.scene = SceneKind::Drone;
            p.distance_m = Some(10.0);
        },
        3,
    );
    // A small disc (31 px) needs a longer batch: a third of a turn.
    let len = 2 * sixth_turn_us(3000.0);
    let t = truth_at(&truth, 2, 10_000 + len / 2);
    let o = batch_of(&ev, t, 10_000, len);
    let first = run(&o, t, &CmaxParams::default(), None);
    assert!((first.rpm - 3000.0).abs() / 3000.0 < 3e-3, "{} from {} events", first.rpm, o.x.len());
    // The tracked search spends far fewer evaluations.
    let t = truth_at(&truth, 2, 17_000 + len / 2);
    let o2 = batch_of(&ev, t, 17_000, len);
    let tracked = run(&o2, t, &CmaxParams::default(), Some(first.omega));
    assert!((tracked.rpm - 3000.0).abs() / 3000.0 < 3e-3, "{}", tracked.rpm);
    assert!(tracked.evaluations * 3 < first.evaluations, "{} vs {}", tracked.evaluations, first.evaluations);
}

#[test]
fn every_objective_and_voting_peaks_near_the_truth() {
    let (ev, truth) = simulate(|p| p.rpm = 4000.0, 4);
    let o = batch_of(&ev, &truth[0], 8_000, 2_000);
    for objective in [Objective::AccSpa, Objective::Acc, Objective::Spa, Objective::Variance, Objective::SumOfSquares] {
        for (voting, blur_px) in [(Voting::Nearest, 0.0), (Voting::Bilinear, 0.0), (Voting::Nearest, 1.0)] {
            let p = CmaxParams { objective, voting, blur_px, direction: Direction::Positive, ..CmaxParams::default() };
            let e = run(&o, &truth[0], &p, None);
            assert!((e.rpm - 4000.0).abs() / 4000.0 < 5e-3, "{objective:?} {voting:?} blur {blur_px}: {}", e.rpm);
        }
    }
}

#[test]
fn objective_is_finite_for_huge_batches() {
    // Half a million events piled on one pixel: exp(h) as written would overflow.
    let n = 500_000;
    let (x, y, t) = (vec![10.0f32; n], vec![10.0f32; n], vec![0.0f32; n]);
    let b = Batch { x: &x, y: &y, t_s: &t, cx: 10.0, cy: 10.0, radius: 5.0 };
    let r = objective(&b, 100.0, &CmaxParams::default(), &mut WarpImage::default());
    assert!(r.is_finite() && r > 0.0, "{r}");
}

#[test]
fn fast_sin_cos_matches_libm() {
    let mut worst: f64 = 0.0;
    for i in -200_000..=200_000 {
        let a = i as f64 * 1.37e-3;
        let (s, c) = crate::cmax::sin_cos(a);
        let (es, ec) = a.sin_cos();
        worst = worst.max((s - es).abs()).max((c - ec).abs());
    }
    assert!(worst < 1e-10, "worst error {worst:e}");
}

#[test]
fn eeppr_recovers_a_constant_speed_from_the_blade_pass_period() {
    // 2400 RPM, 2 blades: the appearance repeats at 80 Hz (12.5 ms, 125 bins of 100 us).
    let (ev, truth) = simulate(
        |p| {
            p.rpm = 2400.0;
            p.duration_s = 0.22;
            p.camera.width = 640;
            p.camera.height = 480;
        },
        4,
    );
    let t = &truth[0];
    let roi = crate::eeppr::Roi {
        x0: (t.cx - t.radius_px) as u16,
        y0: (t.cy - t.radius_px) as u16,
        x1: (t.cx + t.radius_px) as u16,
        y1: (t.cy + t.radius_px) as u16,
    };
    let r = crate::eeppr::estimate(&ev, roi, 200_000, &crate::eeppr::EepprParams::default());
    let f = r.frequency_hz.expect("a frequency");
    assert!((f - 80.0).abs() < 0.5, "{f} Hz, windows {:?}", r.windows.iter().map(|w| w.frequency_hz).collect::<Vec<_>>());
}

#[test]
fn evtach_registration_tracks_a_constant_speed() {
    use crate::evtach::{IcpParams, KdTree, icp, unalias};
    let rpm = 3000.0;
    let (ev, truth) = simulate(|p| p.rpm = rpm, 5);
    let t = &truth[0];
    let slice = |t0: i64| -> Vec<[f64; 2]> {
        (0..ev.len())
            .filter(|&i| ev.t[i] >= t0 && ev.t[i] < t0 + 500 && i % 3 == 0)
            .map(|i| [ev.x[i] as f64 - t.cx, ev.y[i] as f64 - t.cy])
            .collect()
    };
    let (mut omega, mut errors) = (0.0f64, Vec::new());
    let mut prev = slice(5000);
    for k in 1..40 {
        let cur = slice(5000 + 500 * k);
        let tree = KdTree::new(&cur);
        let r = icp(&prev, &vec![1.0; prev.len()], &tree, omega * 5e-4, &IcpParams::default()).expect("registration");
        omega = unalias(r.angle, 2, omega * 5e-4) / 5e-4;
        errors.push((omega.abs() * 60.0 / std::f64::consts::TAU - rpm).abs() / rpm);
        prev = cur;
    }
    let rmae = errors.iter().sum::<f64>() / errors.len() as f64;
    assert!(rmae < 0.03, "RMAE {:.2} %", 100.0 * rmae);
    assert!(omega > 0.0, "the default scene spins with +1 direction");
}

#[test]
fn global_scan_finds_a_distant_small_rotor_in_a_long_noisy_batch() {
    // 50 m at 100 lux: 6-7 px discs, dense background activity. A 180 ms batch (9 turns)
    // thinned to 1500 events, its disc drawn 1.5 times too wide (as noise made the
    // segmentation's radius). A coarse scan on cells a few pixels wide left such a disc a
    // few cells across and picked the 2x alias; the middle-in-time coarse scan finds it.
    let (ev, truth) = simulate(
        |p| {
            p.scene = SceneKind::Drone;
            p.distance_m = Some(50.0);
            p.lux = 100.0;
            p.duration_s = 0.2;
        },
        7,
    );
    for k in 0..6 {
        let t = truth_at(&truth, k, 110_000);
        let wide = PropellerTruth { radius_px: 1.5 * t.radius_px, ..t.clone() };
        let o = batch_of(&ev, &wide, 20_000, 180_000).thinned(1500);
        for global_search in [GlobalSearch::Scan, GlobalSearch::Spectral] {
            let e = run(&o, &wide, &CmaxParams { global_search, ..CmaxParams::default() }, None);
            let err = (e.rpm - t.rpm).abs() / t.rpm;
            // Unfiltered noise and the neighbours' edges in the wide disc cost precision (0.3 %);
            // a false peak or alias is off by 10 % or more.
            assert!(
                err < 1e-2,
                "{global_search:?}, rotor {k}: {:.1} RPM against {:.1} ({} events, r {:.1} px)",
                e.rpm,
                t.rpm,
                o.x.len(),
                wide.radius_px
            );
        }
    }
}

#[test]
fn a_spectral_global_search_finds_the_scans_speed_for_a_fraction_of_the_evaluations() {
    // An indoor rotor either way round, a drone's rotor at 10 m, and three blades fast.
    let scenes: [(SceneKind, f64, i8, u32); 4] = [
        (SceneKind::IndoorTestbed, 3000.0, 1, 2),
        (SceneKind::IndoorTestbed, 3000.0, -1, 2),
        (SceneKind::Drone, 4000.0, 1, 2),
        (SceneKind::IndoorTestbed, 9000.0, 1, 3),
    ];
    for (scene, rpm, direction, blades) in scenes {
        let (ev, truth) = simulate(
            |p| {
                p.scene = scene;
                p.rpm = rpm;
                p.direction = direction;
                p.blades = blades;
                p.distance_m = (scene == SceneKind::Drone).then_some(10.0);
            },
            3,
        );
        let t = truth_at(&truth, 0, 25_000);
        let o = batch_of(&ev, t, 15_000, 20_000);
        let scan = run(&o, t, &CmaxParams::default(), None);
        let spectral = run(&o, t, &CmaxParams { global_search: GlobalSearch::Spectral, ..CmaxParams::default() }, None);
        assert_eq!(spectral.direction, direction, "{scene:?} {rpm}");
        assert!((spectral.rpm - scan.rpm).abs() < 1e-3 * rpm, "{scene:?} {rpm}: {} against the scan's {}", spectral.rpm, scan.rpm);
        assert!(
            spectral.evaluations * 3 < scan.evaluations,
            "{scene:?} {rpm}: {} evaluations, the scan {}",
            spectral.evaluations,
            scan.evaluations
        );
    }
}

/// `n` points filling a disc of `radius` about `c` (a deterministic sunflower spiral).
fn filled_disc(c: [f32; 2], radius: f32, n: usize) -> Vec<[f32; 2]> {
    (0..n)
        .map(|i| {
            let r = radius * ((i as f32 + 0.5) / n as f32).sqrt();
            let a = i as f32 * 2.399_963;
            [c[0] + r * a.cos(), c[1] + r * a.sin()]
        })
        .collect()
}

#[test]
fn infer_k_counts_separate_discs_and_keeps_one_disc_whole() {
    use crate::kmeans::infer_k;
    let one = filled_disc([100.0, 100.0], 30.0, 2000);
    let c = infer_k(&one, 8, 0.55, 1);
    eprintln!("one disc: {:?}", c.silhouettes);
    assert_eq!(c.k, 1, "{:?}", c.silhouettes);
    // A hexacopter at 50 m: 6.5 px discs on a 19.75 px ring (gaps of 7 px).
    let mut six = Vec::new();
    for j in 0..6 {
        let a = j as f32 * std::f32::consts::TAU / 6.0;
        six.extend(filled_disc([640.0 + 19.75 * a.cos(), 360.0 + 19.75 * a.sin()], 6.5, 400));
    }
    let c = infer_k(&six, 8, 0.55, 1);
    eprintln!("six discs: {:?}", c.silhouettes);
    assert_eq!(c.k, 6, "{:?}", c.silhouettes);
    let two: Vec<[f32; 2]> = filled_disc([50.0, 50.0], 20.0, 800).into_iter().chain(filled_disc([120.0, 60.0], 20.0, 800)).collect();
    assert_eq!(infer_k(&two, 8, 0.55, 1).k, 2);
}

#[test]
fn nearest_voting_score_table_equals_the_exponentials() {
    // A reference image: events rotated, rounded to cells, counted in a map; the objective
    // in closed form. The table path must agree for counts below and above its length.
    let (ev, truth) = simulate(|_| {}, 4);
    let t = &truth[0];
    let o = batch_of(&ev, t, 10_000, 2_000);
    let mut x = o.x.clone();
    let (mut y, mut ts) = (o.y.clone(), o.t.clone());
    // 70,000 copies of one event push a cell beyond the table's cap (65,536 counts).
    for _ in 0..70_000 {
        x.push(o.x[0]);
        y.push(o.y[0]);
        ts.push(o.t[0]);
    }
    let b = Batch { x: &x, y: &y, t_s: &ts, cx: t.cx, cy: t.cy, radius: t.radius_px };
    let p = CmaxParams::default();
    let omega = 3000.0 * std::f64::consts::TAU / 60.0;
    let got = objective(&b, omega, &p, &mut WarpImage::default());
    let half = b.radius + 2.0;
    let side = (2.0 * half).ceil() as i64 + 1;
    let mut counts = std::collections::HashMap::new();
    for k in 0..b.len() {
        let (s, c) = crate::cmax::sin_cos(-omega * b.t_s[k] as f64);
        let (dx, dy) = (b.x[k] as f64 - b.cx, b.y[k] as f64 - b.cy);
        let u = (b.cx + dx * c - dy * s - (b.cx - half) + 0.5) as i64;
        let v = (b.cy + dx * s + dy * c - (b.cy - half) + 0.5) as i64;
        if (0..side).contains(&u) && (0..side).contains(&v) {
            *counts.entry((u, v)).or_insert(0u32) += 1;
        }
    }
    let scale = (b.len() as f64 / 600.0).max(1.0);
    let empty = (side * side) as f64 - counts.len() as f64;
    let expect: f64 =
        counts.values().map(|&n| crate::cmax::cell_score(n as f64 / scale, &p)).sum::<f64>() + empty * (1.0 + 1.0 / p.epsilon);
    assert!(counts.values().any(|&n| n as usize >= 256), "a cell beyond the table");
    assert!((got - expect).abs() <= 1e-9 * expect.abs(), "{got} vs {expect}");
}

#[test]
fn a_search_started_at_an_n_blade_alias_is_brought_back() {
    let rpm = 3000.0;
    let (ev, truth) = simulate(|p| p.rpm = rpm, 2);
    let len = 2_000;
    let o = batch_of(&ev, &truth[0], 12_000, len);
    let b = Batch { x: &o.x, y: &o.y, t_s: &o.t, cx: truth[0].cx, cy: truth[0].cy, radius: truth[0].radius_px };
    let omega = rpm * std::f64::consts::TAU / 60.0;
    // The 2-blade alias of a 2 ms batch: 2π / (2 · 2 ms) above the speed, 15,000 RPM away.
    let alias = omega + std::f64::consts::TAU / (2.0 * b.half_span() * 2.0);
    // Narrow tracking windows: the search stays near where it starts.
    let p = CmaxParams { rpm_max: 20_000.0, track_window: 0.01, track_window_min: 0.005, ..CmaxParams::default() };
    let mut img = WarpImage::default();
    let stuck = estimate(&b, &p, Some(alias), &mut img).expect("estimate");
    assert!((stuck.rpm - rpm).abs() > 1000.0, "a prior at the alias keeps the search there: {} RPM", stuck.rpm);
    let checked = crate::cmax::estimate_checking_aliases(&b, &p, Some(alias), 2, &mut img).expect("estimate");
    assert!((checked.rpm - rpm).abs() < 3.0, "{} RPM (stuck at {} RPM, span {} s)", checked.rpm, stuck.rpm, b.half_span() * 2.0);
    assert!(checked.objective > stuck.objective);
}

#[test]
fn a_first_estimate_is_replaced_only_by_a_speed_its_batch_prefers() {
    let rpm = 4000.0;
    let (ev, truth) = simulate(|p| p.rpm = rpm, 3);
    let o = batch_of(&ev, &truth[0], 10_000, 4_000);
    let b = Batch { x: &o.x, y: &o.y, t_s: &o.t, cx: truth[0].cx, cy: truth[0].cy, radius: truth[0].radius_px };
    let p = CmaxParams { track_window: 0.02, track_window_min: 0.01, ..CmaxParams::default() };
    let mut img = WarpImage::default();
    let omega = rpm * std::f64::consts::TAU / 60.0;
    // A first estimate stuck 7 % low (a neighbouring peak), searched there with narrow windows.
    let wrong = estimate(&b, &p, Some(0.93 * omega), &mut img).expect("estimate");
    assert!((wrong.rpm - rpm).abs() > 100.0, "the narrow search stays low: {} RPM", wrong.rpm);
    let fixed = crate::cmax::rechecked(&b, wrong, Some(omega * 1.003), &p, 2, &mut img);
    assert!((fixed.rpm - rpm).abs() < 4.0, "{} RPM", fixed.rpm);
    // A right first estimate stays when the later speed is the wrong one.
    let right = estimate(&b, &p, Some(omega), &mut img).expect("estimate");
    let kept = crate::cmax::rechecked(&b, right, Some(0.93 * omega), &p, 2, &mut img);
    assert_eq!(kept.omega, right.omega);
}

#[test]
fn a_batch_refines_what_a_coarser_scan_of_it_nominated() {
    // The batcher's scan (its 400-event subset, nearest votes) nominates; the estimator's
    // (every event, bilinear) refines those and lands where its own global scan does, for
    // far fewer evaluations.
    let rpm = 4200.0;
    let (ev, truth) = simulate(|p| p.rpm = rpm, 5);
    let o = batch_of(&ev, &truth[0], 12_000, 2 * sixth_turn_us(rpm));
    let (b, thin) = (o.batch(&truth[0]), o.thinned(400));
    let sub = thin.batch(&truth[0]);
    let (mut img, mut nominees) = (WarpImage::default(), Vec::new());
    let coarse = crate::cmax::estimate_nominating(&sub, &CmaxParams::default(), None, &mut img, &mut nominees).expect("coarse");
    assert!(!nominees.is_empty() && nominees.iter().any(|n| (n.omega - coarse.omega).abs() <= n.bracket), "{nominees:?}");
    let fine = CmaxParams { voting: Voting::Bilinear, ..CmaxParams::default() };
    let global = estimate(&b, &fine, None, &mut img).expect("global");
    let refined = crate::cmax::estimate_from_nominees(&b, &fine, &nominees, &mut img).expect("refined");
    assert!((refined.rpm - rpm).abs() / rpm < 1e-3, "{} RPM from {} events", refined.rpm, o.x.len());
    assert!((refined.rpm - global.rpm).abs() < 0.5, "refined {} vs global {}", refined.rpm, global.rpm);
    assert!(refined.evaluations * 4 < global.evaluations, "{} vs {}", refined.evaluations, global.evaluations);
    // Only nominees inside the range and direction count; none left is no estimate.
    let elsewhere = CmaxParams { rpm_min: 6000.0, rpm_max: 9000.0, ..fine.clone() };
    assert_eq!(crate::cmax::estimate_from_nominees(&b, &elsewhere, &nominees, &mut img), None);
    // About a prior nothing is nominated.
    crate::cmax::estimate_nominating(&sub, &CmaxParams::default(), Some(coarse.omega), &mut img, &mut nominees).expect("tracked");
    assert!(nominees.is_empty(), "{nominees:?}");
}

#[test]
fn a_spectral_search_hands_on_its_candidates_best_speeds_a_few_steps_wide() {
    // The batcher's warm-up (20 ms, its 400-event subset, nearest votes) searched from the
    // spectrum hands on each candidate's best speed a few steps wide; the estimator (every
    // event, bilinear) refines those where its own global scan lands, for fewer evaluations
    // than the scans' brackets cost it. A third of a turn shows no clear spectral peak: the
    // coarse scans search it, and nominate as before.
    let rpm = 4200.0;
    let (ev, truth) = simulate(|p| p.rpm = rpm, 5);
    let fine = CmaxParams { voting: Voting::Bilinear, ..CmaxParams::default() };
    let mut img = WarpImage::default();
    for (len, spectral_peaks) in [(20_000, true), (2 * sixth_turn_us(rpm), false)] {
        let o = batch_of(&ev, &truth[0], 12_000, len);
        let (b, thin) = (o.batch(&truth[0]), o.thinned(400));
        let sub = thin.batch(&truth[0]);
        let global = estimate(&b, &fine, None, &mut img).expect("global");
        let mut by = Vec::new();
        for global_search in [GlobalSearch::Scan, GlobalSearch::Spectral] {
            let mut nominees = Vec::new();
            let p = CmaxParams { global_search, ..CmaxParams::default() };
            crate::cmax::estimate_nominating(&sub, &p, None, &mut img, &mut nominees).expect("nominated");
            let refined = crate::cmax::estimate_from_nominees(&b, &fine, &nominees, &mut img).expect("refined");
            assert!(
                (refined.rpm - global.rpm).abs() < 0.5,
                "{len} us, {global_search:?}: refined {} vs global {}",
                refined.rpm,
                global.rpm
            );
            by.push((nominees, refined.evaluations));
        }
        let ((scanned, scan_cost), (spectral, spectral_cost)) = (&by[0], &by[1]);
        if spectral_peaks {
            let step = crate::cmax::half_pixel_step(b.radius, b.half_span());
            assert!(spectral.iter().all(|n| n.bracket <= 4.0 * step * 1.01), "{spectral:?}");
            assert!(spectral_cost * 2 < *scan_cost, "{spectral_cost} vs {scan_cost}");
        } else {
            assert_eq!(scanned, spectral);
        }
    }
}

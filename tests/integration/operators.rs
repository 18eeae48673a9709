//! Known-answer tests per operator: synthetic input, exact expected output.

use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use eventpro_events::{EventPacket, Nominee, SensorSize};
use eventpro_graph::yaml::Yaml;
use eventpro_graph::{BuildContext, ColumnData, EventMsg, Message, Operator, Outputs, PrepareContext};

const SENSOR: SensorSize = SensorSize { width: 64, height: 48 };

fn build(op: &str, params: &str) -> Box<dyn Operator> {
    let spec = eventpro_operators::registry().get(op).expect("op");
    let yaml = Yaml::parse(params, "test").expect("yaml");
    let ctx = PrepareContext { base_dir: ".".into(), params: yaml.clone() };
    let prepared = (spec.prepare)(&yaml, &ctx).unwrap_or_else(|p| panic!("{p:?}"));
    let bctx = BuildContext {
        node: "n".into(),
        graph_name: "g".into(),
        trial: "t".into(),
        seed: 1,
        run_dir: std::env::temp_dir(),
        duration_limit_us: None,
    };
    (prepared.build)(&bctx).unwrap_or_else(|e| panic!("{e}"))
}

fn events(ts: &[(i64, u16, u16, u8)]) -> Message {
    events_on(SENSOR, ts)
}

/// A packet of events (t, x, y, p) from a sensor of that size.
fn events_on(sensor: SensorSize, ts: &[(i64, u16, u16, u8)]) -> Message {
    let mut p = EventPacket::default();
    for &(t, x, y, pol) in ts {
        p.push(t, x, y, pol);
    }
    let t_end_us = p.last_t().unwrap_or(0);
    Message::Events(Arc::new(EventMsg { sensor, events: p, t_end_us }))
}

/// The event packets an operator emitted on port 0.
fn emitted_events(out: &[(usize, Message)]) -> Vec<EventPacket> {
    out.iter().filter(|(port, _)| *port == 0).map(|(_, m)| m.events().expect("events").events.clone()).collect()
}

/// Feeds messages (port, msg), then finishes; returns everything emitted.
fn drive(op: &mut dyn Operator, input: Vec<(usize, Message)>) -> Vec<(usize, Message)> {
    let mut out = Outputs::new(Arc::new(AtomicBool::new(false)));
    let mut all = Vec::new();
    for (port, msg) in input {
        op.process(port, &msg, &mut out).expect("process");
        all.extend(out.take());
    }
    op.finish(&mut out).expect("finish");
    all.extend(out.take());
    all
}

fn u64_col(msgs: &[(usize, Message)], name: &str) -> Vec<u64> {
    msgs.iter()
        .filter_map(|(_, m)| m.rows())
        .flat_map(|r| match r.table.column(name) {
            Some(ColumnData::U64(v)) => v.clone(),
            other => panic!("column {name}: {other:?}"),
        })
        .collect()
}

#[test]
fn event_rate_counts_exact_windows_including_empty_ones() {
    let mut op = build("stats.event_rate", "window_us: 10");
    let out =
        drive(op.as_mut(), vec![(0, events(&[(3, 0, 0, 1), (9, 0, 0, 0), (10, 0, 0, 1)])), (0, events(&[(15, 0, 0, 1), (42, 0, 0, 0)]))]);
    // Windows [0,10) [10,20) [20,30) [30,40) [40,50).
    assert_eq!(u64_col(&out, "events"), vec![2, 2, 0, 0, 1]);
    assert_eq!(u64_col(&out, "on_events"), vec![1, 2, 0, 0, 0]);
    let starts: Vec<i64> = out
        .iter()
        .filter_map(|(_, m)| m.rows())
        .flat_map(|r| match r.table.column("t_start_us") {
            Some(ColumnData::I64(v)) => v.clone(),
            _ => panic!(),
        })
        .collect();
    assert_eq!(starts, vec![0, 10, 20, 30, 40]);
}

#[test]
fn roi_keeps_exactly_the_rectangle_and_time_window() {
    let mut op = build("filter.roi", "{ rect: [10, 10, 5, 5], t_start_us: 100, t_end_us: 200 }");
    let out = drive(
        op.as_mut(),
        vec![(0, events(&[(100, 10, 10, 1), (150, 14, 14, 0), (150, 15, 14, 1), (150, 9, 12, 1), (199, 12, 12, 1), (200, 12, 12, 1)]))],
    );
    let kept = out[0].1.events().expect("events");
    assert_eq!(kept.events.t, vec![100, 150, 199]);
    assert_eq!(kept.events.x, vec![10, 14, 12]);
}

#[test]
fn merge_interleaves_by_time_with_ties_to_a() {
    let mut op = build("events.merge", "{}");
    let out = drive(
        op.as_mut(),
        vec![
            (0, events(&[(1, 1, 0, 1), (5, 2, 0, 1)])),
            (1, events(&[(2, 3, 0, 0), (5, 4, 0, 0), (9, 5, 0, 0)])),
            (0, events(&[(9, 6, 0, 1)])),
        ],
    );
    let mut all = EventPacket::default();
    for (_, m) in &out {
        all.extend_from(&m.events().expect("events").events);
    }
    assert_eq!(all.t, vec![1, 2, 5, 5, 9, 9]);
    assert_eq!(all.x, vec![1, 3, 2, 4, 6, 5], "ties: input a first");
}

#[test]
fn params_check_rejects_bad_values_with_field_names() {
    let spec = eventpro_operators::registry().get("filter.roi").expect("op");
    let yaml = Yaml::parse("{ rect: [0, 0, 0, 5], t_start_us: 10, t_end_us: 5 }", "test").expect("yaml");
    let ctx = PrepareContext { base_dir: ".".into(), params: yaml.clone() };
    let problems = match (spec.prepare)(&yaml, &ctx) {
        Ok(_) => panic!("should fail"),
        Err(p) => p,
    };
    let fields: Vec<_> = problems.iter().filter_map(|p| p.field.clone()).collect();
    assert_eq!(fields, vec!["rect", "t_end_us"]);
}

#[test]
fn heatmap_drops_sparse_and_unipolar_cells_exactly() {
    // One 1000 us window, 5 px cells: cell A (0..5) gets 6 balanced events, cell B (10..15)
    // 6 ON-only events, cell C (20..25) one event. Mean over non-empty cells = 13/3; a third
    // of it is 1.44, so C (1 event) is dropped for its count, B for its polarity.
    let mut op = build("filter.heatmap", "{ window_us: 1000, bin_px: 5 }");
    let mut ev = Vec::new();
    for i in 0..6 {
        ev.push((10 * i as i64, 1, 1, (i % 2) as u8));
        ev.push((10 * i as i64 + 1, 11, 1, 1));
    }
    ev.push((100, 21, 1, 1));
    ev.sort();
    ev.push((1500, 1, 1, 1)); // opens the next window, closing the first
    let out = drive(op.as_mut(), vec![(0, events(&ev))]);
    let kept = emitted_events(&out);
    assert_eq!(kept[0].len(), 6, "cell A only");
    assert!(kept[0].x.iter().all(|&x| x == 1));
    assert_eq!(u64_col(&out, "dropped_count"), vec![1, 0]);
    assert_eq!(u64_col(&out, "dropped_polarity"), vec![6, 1]);
}

#[test]
fn heatmap_with_one_cell_and_a_sensor_change_mid_window_keeps_every_event() {
    // bin_px 64 on the 64 x 48 sensor: one cell, which every event hits (the touched list's
    // spare slot is written by each). A packet of a larger sensor within the same window
    // makes the filter count the window's events again in the new grid: none is lost.
    let mut op = build("filter.heatmap", "{ window_us: 1000, bin_px: 64, polarity_balance: 0.5 }");
    let first: Vec<_> = (0..4).map(|i| (10 * i as i64, 3 * i as u16, 2, (i % 2) as u8)).collect();
    let larger: Vec<_> = (0..4u16).map(|i| (100 + i as i64, 60 + i, 40, (i % 2) as u8)).collect();
    let wider = SensorSize { width: 128, height: 96 };
    let out = drive(op.as_mut(), vec![(0, events(&first)), (0, events_on(wider, &larger)), (0, events_on(wider, &[(1500, 1, 1, 1)]))]);
    let kept = emitted_events(&out);
    assert_eq!(kept[0].t, vec![0, 10, 20, 30, 100, 101, 102, 103]);
    assert_eq!(u64_col(&out, "events_in"), vec![8, 1]);
}

#[test]
fn heatmap_filters_a_window_arriving_in_many_packets_as_in_one() {
    // A bipolar blob (kept) and lone unipolar events (dropped) over 12 ms: three 5 ms windows,
    // fed whole and then cut into packets of 7 events that straddle the windows' edges. The
    // filter counts each run as it arrives and gathers the kept events from the packets it
    // holds: the same events must come out, in the same order, and the same stats.
    let mut all = Vec::new();
    for t in (0..12_000i64).step_by(10) {
        let k = (t / 10) as u16;
        all.push((t, 20 + k % 5, 20 + (k / 5) % 5, (k % 2) as u8));
        if k.is_multiple_of(37) {
            all.push((t, 50 + k % 7, 5, 1));
        }
    }
    let run = |packets: Vec<(usize, Message)>| {
        let mut op = build("filter.heatmap", "{}");
        let out = drive(op.as_mut(), packets);
        let mut kept = EventPacket::default();
        for (_, m) in out.iter().filter(|(port, _)| *port == 0) {
            let e = &m.events().expect("events").events;
            kept.extend_from_range(e, 0..e.len());
        }
        (kept, u64_col(&out, "events_in"), u64_col(&out, "kept"))
    };
    let whole = run(vec![(0, events(&all))]);
    assert_eq!(whole.1.len(), 3, "three windows");
    assert!(!whole.0.is_empty() && whole.0.len() < all.len(), "the blob is kept, the lone events go: {} of {}", whole.0.len(), all.len());
    let pieces = all.chunks(7).map(|c| (0, events(c))).collect();
    assert_eq!(run(pieces), whole);
}

#[test]
fn heatmap_rate_controller_thins_a_dense_window_to_its_rate_and_leaves_a_sparse_one() {
    // Window 1 (0-999 us): a 5x5 px blob of 20,000 balanced events, 20 events/us; window 2
    // (1000-1999 us): 400 events, 0.4/us. A 4 M events/s cap passes about 4,000 of the first
    // (each by its own hash: binomial, sd 57) and all of the second.
    let blob = |t0: i64, n: i64, per_us: i64| (0..n).map(move |i| (t0 + i / per_us, (i % 5) as u16, ((i / 5) % 5) as u16, (i % 2) as u8));
    let mut ev: Vec<_> = blob(0, 20_000, 20).collect();
    ev.extend((0..400i64).map(|i| (1000 + 2 * i, (i % 5) as u16, ((i / 5) % 5) as u16, (i % 2) as u8)));
    ev.push((2500, 1, 1, 1)); // closes the second window
    const CAPPED: &str = "{ window_us: 1000, bin_px: 5, max_rate_mev_s: 4 }";
    let run = |params: &str, packets: Vec<(usize, Message)>| {
        let mut op = build("filter.heatmap", params);
        let out = drive(op.as_mut(), packets);
        (emitted_events(&out), u64_col(&out, "kept"), u64_col(&out, "dropped_rate"))
    };
    let (all, kept_all, by_rate_off) = run("{ window_us: 1000, bin_px: 5 }", vec![(0, events(&ev))]);
    assert_eq!(kept_all[..2], [20_000, 400]);
    assert_eq!(by_rate_off[..2], [0, 0], "off by default");
    let (thin, kept, by_rate) = run(CAPPED, vec![(0, events(&ev))]);
    assert!((3800..4200).contains(&kept[0]), "{kept:?}");
    // A thinned window's packet has room for what it kept, not for the 20,000 before the
    // thinning: a queue of them holds that room.
    let mut op = build("filter.heatmap", CAPPED);
    let out = drive(op.as_mut(), vec![(0, events(&ev))]);
    let first = out.iter().find_map(|(port, m)| (*port == 0).then(|| m.events()).flatten()).expect("a window");
    let room = first.events.t.capacity();
    assert!(room >= first.events.len() && room < 5_000, "room for {room} events, {} kept", first.events.len());
    assert_eq!(kept[0] + by_rate[0], 20_000, "every event kept or counted as dropped");
    assert_eq!((kept[1], by_rate[1]), (400, 0), "a window under the cap passes whole");
    assert_eq!(thin[1], all[1]);
    // The kept events are a subsequence of the window's, and no pixel of the blob is left out.
    let mut rest = (0..all[0].len()).map(|i| (all[0].t[i], all[0].x[i], all[0].y[i], all[0].p[i]));
    assert!((0..thin[0].len()).all(|i| rest.any(|e| e == (thin[0].t[i], thin[0].x[i], thin[0].y[i], thin[0].p[i]))));
    let pixels: std::collections::BTreeSet<(u16, u16)> = thin[0].x.iter().zip(&thin[0].y).map(|(&x, &y)| (x, y)).collect();
    assert_eq!(pixels.len(), 25, "no pixel of the blob left out");
    // The same events on every run, and however the stream is cut into packets: the hash is
    // of each event's index in the stream, carried across packets and windows (a second dense
    // window, thinned too).
    let mut two = ev.clone();
    two.pop();
    two.extend(blob(3000, 20_000, 20));
    two.push((4500, 1, 1, 1));
    let whole = run(CAPPED, vec![(0, events(&two))]);
    assert!(whole.2[0] > 15_000 && whole.2[1] == 0 && whole.2[2] > 15_000, "the second dense window is thinned too: {:?}", whole.2);
    assert_eq!(run(CAPPED, two.chunks(777).map(|c| (0, events(c))).collect()), whole);
    assert_eq!(run(CAPPED, vec![(0, events(&ev))]).0, thin);
}

#[test]
fn heatmap_count_reference_events_resists_dense_background_noise() {
    // One cell with 30 balanced events and 20 cells with one noise event each. Mean over
    // non-empty cells: 50/21 = 2.4, a third is 0.79, so `cells` keeps everything; the
    // event-weighted mean (900 + 20) / 50 = 18.4, a third is 6.1, so `events` drops the noise.
    let mut ev: Vec<(i64, u16, u16, u8)> = (0..30).map(|i| (i as i64 * 10, 2, 2, (i % 2) as u8)).collect();
    for k in 0..20u16 {
        ev.push((5 + k as i64 * 13, 7 + 5 * (k % 10), 12 + 5 * (k / 10) * 2, (k % 2) as u8));
    }
    ev.sort();
    ev.push((1500, 1, 1, 1));
    for (reference, kept) in [("cells", 50), ("events", 30)] {
        let mut op =
            build("filter.heatmap", &format!("{{ window_us: 1000, bin_px: 5, polarity_balance: 0.5, count_reference: {reference} }}"));
        let out = drive(op.as_mut(), vec![(0, events(&ev))]);
        assert_eq!(u64_col(&out, "kept")[0], kept, "{reference}");
    }
}

/// Blades along `sides` (1: one way from the hub, -1: the other) from `radii` px, spinning at
/// `rpm` about (32, 24): an event every 20 us at each pixel of their length for `len_us`.
fn spinning(rpm: f64, len_us: i64, radii: std::ops::RangeInclusive<i32>, sides: &[f64]) -> Vec<(i64, u16, u16, u8)> {
    let omega = rpm * std::f64::consts::TAU / 60.0;
    let mut ev = Vec::new();
    for t in (0..len_us).step_by(20) {
        let a = omega * t as f64 * 1e-6;
        for r in radii.clone() {
            for side in sides {
                let (x, y) = (32.0 + side * r as f64 * a.cos(), 24.0 + side * r as f64 * a.sin());
                ev.push((t, x.round() as u16, y.round() as u16, (r % 2) as u8));
            }
        }
    }
    ev
}

/// A two-blade bar, radius 3-18 px.
fn spinning_bar(rpm: f64, len_us: i64) -> Vec<(i64, u16, u16, u8)> {
    spinning(rpm, len_us, 3..=18, &[1.0, -1.0])
}

/// One blade (a bar from the hub out to 18 px): not symmetric, so its events' centroid
/// orbits the hub.
fn spinning_blade(rpm: f64, len_us: i64) -> Vec<(i64, u16, u16, u8)> {
    spinning(rpm, len_us, 2..=18, &[1.0])
}

/// The estimates `cmax.rotation` with `params` makes of `batches`.
fn cmax_speeds(params: &str, batches: &[Arc<eventpro_graph::EventBatch>]) -> Vec<eventpro_graph::SpeedEstimate> {
    let mut op = build("cmax.rotation", params);
    let out = drive(op.as_mut(), batches.iter().map(|b| (0, Message::Batch(b.clone()))).collect());
    out.iter().filter_map(|(_, m)| if let Message::Speed(s) = m { Some(s.estimates.clone()) } else { None }).flatten().collect()
}

/// (t_start_us, t_us, rpm) of each estimate `cmax.rotation` with `params` makes of `batches`.
fn cmax_estimates(params: &str, batches: &[Arc<eventpro_graph::EventBatch>]) -> Vec<(i64, i64, f64)> {
    cmax_speeds(params, batches).iter().map(|e| (e.t_start_us, e.t_us, e.rpm)).collect()
}

#[test]
fn cmax_over_whole_turns_waits_for_them_and_a_short_stream_gets_one_estimate() {
    // 1500 RPM: a turn is 40 ms, two 80 ms; 5 ms batches of every event.
    let ev = spinning_blade(1500.0, 200_000);
    let b = batched("{ mode: fixed_time, batch_us: 5000, sample_events: 0 }", &ev);
    let params = "{ blades: 1, centre: fit, rpm_range: [500, 6000], min_span_turns: 2, verify_first: false, min_interval_us: 0 }";
    let spanned = cmax_estimates(params, &b);
    assert!(!spanned.is_empty());
    for &(start, end, rpm) in &spanned {
        // Every window spans two turns, to a batch (at the tracked speed, not the truth).
        assert!((79_000..=86_000).contains(&(end - start)), "window {start}-{end} us");
        assert!((rpm - 1500.0).abs() / 1500.0 < 2e-4, "{rpm} RPM in {start}-{end} us");
    }
    // Batches alone: estimates from the axis fit on, each over its own 5 ms (an eighth of a
    // turn), biased by the fitted axis's error (0.6-0.9 % here).
    let alone = cmax_estimates(&params.replace("min_span_turns: 2", "min_span_turns: 0"), &b);
    assert!(alone.iter().all(|&(s, e, _)| e - s <= 5000) && alone.len() > spanned.len(), "{alone:?}");
    let mean_error = alone.iter().map(|e| (e.2 - 1500.0).abs() / 1500.0).sum::<f64>() / alone.len() as f64;
    assert!(mean_error > 3e-3, "{alone:?}");
    assert!(alone[0].1 < spanned[0].1, "the windows wait for two turns: {} vs {} us", alone[0].1, spanned[0].1);
    // The batches held until the axis was fitted (the first two) join the first window.
    assert!(alone[0].0 > 0 && spanned[0].0 == 0, "{alone:?}\n{spanned:?}");
    // Batches skipped by `min_interval_us` (every other one here) still join the windows:
    // all of their events, 16 batches of 4,250.
    let sparse = cmax_speeds(&params.replace("min_interval_us: 0", "min_interval_us: 10000, span_events: 0"), &b);
    assert!(sparse.len() < spanned.len() && sparse.iter().all(|e| e.batch_events >= 16 * 4250), "{sparse:?}");
    assert!(sparse.iter().all(|e| (e.rpm - 1500.0).abs() / 1500.0 < 2e-4), "{sparse:?}");
    // A stream shorter than two turns: one estimate, over all of it.
    let short: Vec<_> = b.iter().filter(|b| b.t_end_us <= 60_000).cloned().collect();
    let once = cmax_estimates(params, &short);
    assert_eq!(once.len(), 1, "{once:?}");
    assert!((once[0].0, once[0].1) == (0, 60_000) && (once[0].2 - 1500.0).abs() / 1500.0 < 5e-4, "{once:?}");
}

#[test]
fn cmax_over_a_blade_period_cancels_a_two_blade_discs_shape_taken_as_a_circle() {
    // A two-blade bar drawn on an ellipse of axis ratio 0.92, handed over as a circle (what
    // the segmentation does below `min_tilt_deg`), at 3000 RPM: a blade period is 10 ms and
    // each 8 ms batch sees 0.8 of one. About the circle the bar's angle runs fast and slow
    // twice a turn, so a batch's speed follows the part it saw.
    let omega = 3000.0 * std::f64::consts::TAU / 60.0;
    let mut ev = Vec::new();
    for t in (0..240_000i64).step_by(20) {
        let a = omega * t as f64 * 1e-6;
        for r in 3..=18 {
            for side in [1.0, -1.0] {
                let (x, y) = (32.0 + side * r as f64 * a.cos(), 24.0 + 0.92 * side * r as f64 * a.sin());
                ev.push((t, x.round() as u16, y.round() as u16, (r % 2) as u8));
            }
        }
    }
    let b = batched("{ mode: fixed_time, batch_us: 8000, sample_events: 0 }", &ev);
    let params = "{ blades: 2, rpm_range: [500, 6000], min_interval_us: 0, verify_first: false, min_span_turns: 0.5, max_span_us: 20000, span_events: 0, span_events_of_newest_batch: true }";
    let mean_error = |e: &[eventpro_graph::SpeedEstimate]| e.iter().map(|e| (e.rpm - 3000.0).abs() / 3000.0).sum::<f64>() / e.len() as f64;
    let spanned = cmax_speeds(params, &b);
    let alone = cmax_speeds(&params.replace("min_span_turns: 0.5", "min_span_turns: 0"), &b);
    // (The stream's last batch ends at its last event, 20 us short.)
    assert!(alone.iter().all(|e| (7980..=8000).contains(&(e.t_us - e.t_start_us))), "{alone:?}");
    // Each window is two batches (16 ms, over a blade period), thinned to one batch's events;
    // without the thinning, both batches' events.
    let per_batch = b[0].events.len() as u32;
    for e in &spanned {
        assert!((15_980..=16_000).contains(&(e.t_us - e.t_start_us)) && e.batch_events.abs_diff(per_batch) <= 1, "{e:?}");
    }
    let whole = cmax_speeds(&params.replace("span_events_of_newest_batch: true", "span_events_of_newest_batch: false"), &b);
    assert!(whole.iter().take(whole.len() - 1).all(|e| e.batch_events.abs_diff(2 * per_batch) <= 1), "{whole:?}");
    let (spanned_error, alone_error) = (mean_error(&spanned), mean_error(&alone));
    assert!(alone_error > 3.0 * spanned_error, "alone {alone_error:.5}, over a blade period {spanned_error:.5}");
    // Windows longer than max_span_us: each batch alone again.
    let capped = cmax_speeds(&params.replace("max_span_us: 20000", "max_span_us: 10000"), &b);
    assert!(capped.iter().all(|e| e.t_us - e.t_start_us <= 8000) && (mean_error(&capped) - alone_error).abs() < 1e-12, "{capped:?}");
}

#[test]
fn cmax_first_estimate_recovers_from_a_batcher_prior_of_the_wrong_sign() {
    // A two-blade bar at +3000 RPM, and over its hub a shorter one turning the other way at
    // 700 RPM: a sharp image at -700 RPM too, a local maximum a search about it stays
    // in. The batcher's prior says -700 RPM (a randomized row's warm-up went as wrong: 5
    // blades at 43°, 100 lux, where the wrong sign's image scored 0.2 % below the truth's).
    let mut ev = spinning_bar(3000.0, 40_000);
    ev.extend(spinning(-700.0, 40_000, 4..=9, &[1.0, -1.0]));
    ev.sort_by_key(|e| e.0);
    let wrong = -700.0 * std::f64::consts::TAU / 60.0;
    let b: Vec<_> = batched("{ mode: fixed_time, batch_us: 5000, sample_events: 0 }", &ev)
        .into_iter()
        .map(|b| Arc::new(eventpro_graph::EventBatch { prior_omega: Some(wrong), ..(*b).clone() }))
        .collect();
    let params = "{ blades: 2, rpm_range: [500, 6000], min_interval_us: 0 }";
    let first = &cmax_speeds(params, &b)[0];
    assert_eq!(first.direction, 1, "{first:?}");
    assert!((first.rpm - 3000.0).abs() / 3000.0 < 1e-2, "{first:?}");
    // Without the first estimate's check, the prior's sign holds.
    let unchecked = &cmax_speeds(&params.replace("min_interval_us: 0", "min_interval_us: 0, verify_first: false"), &b)[0];
    assert_eq!(unchecked.direction, -1, "{unchecked:?}");
}

#[test]
fn cmax_first_check_refines_what_the_batcher_nominated_for_a_held_batch() {
    // The scene of the wrong-sign test: the batcher's prior says -700 RPM for a +3000 RPM
    // bar. Its first batch, held until the disc's shape is known, carried what the
    // batcher's global scan nominated; the first estimated batch's check refines those (their
    // brackets widened to track_window_min) instead of scanning the whole range. Nominated
    // near the truth, the check finds it; nominated only near 2000 RPM, it cannot.
    let mut ev = spinning_bar(3000.0, 40_000);
    ev.extend(spinning(-700.0, 40_000, 4..=9, &[1.0, -1.0]));
    ev.sort_by_key(|e| e.0);
    let rad_s = |rpm: f64| rpm * std::f64::consts::TAU / 60.0;
    let with = |rpm: f64| -> Vec<Arc<eventpro_graph::EventBatch>> {
        let b = batched("{ mode: fixed_time, batch_us: 5000, sample_events: 0 }", &ev);
        b.iter()
            .enumerate()
            .map(|(i, b)| {
                let nominees = if i == 0 { vec![Nominee { omega: rad_s(rpm), bracket: 1.0 }] } else { Vec::new() };
                Arc::new(eventpro_graph::EventBatch { prior_omega: Some(rad_s(-700.0)), shape_settled: i > 0, nominees, ..(**b).clone() })
            })
            .collect()
    };
    let params = "{ blades: 2, rpm_range: [500, 6000], min_interval_us: 0 }";
    let found = &cmax_speeds(params, &with(3030.0))[0];
    assert_eq!(found.t_us, 10_000, "the held batch is not estimated: {found:?}");
    assert!(found.direction == 1 && (found.rpm - 3000.0).abs() / 3000.0 < 1e-2, "{found:?}");
    let missed = &cmax_speeds(params, &with(2000.0))[0];
    assert_eq!(missed.direction, -1, "{missed:?}");
}

#[test]
fn cmax_first_estimate_refines_the_batchers_nominees_in_its_range() {
    // A two-blade bar at 3000 RPM in batches without a prior. Told by the batcher that its
    // scan nominated 2000 RPM (within 5 rad/s), the first estimate refines that instead of
    // scanning the whole range: there it finds the best near 2000 RPM (within the bracket
    // and three steps, where the batch scores the located best two steps either way and
    // Brent's method one more: 38 rad/s or 363 RPM), not the truth. Nominees outside the
    // estimator's range are no help: it scans globally and finds 3000 RPM.
    let ev = spinning_bar(3000.0, 40_000);
    let rad_s = |rpm: f64| rpm * std::f64::consts::TAU / 60.0;
    let with = |rpm: f64| -> Vec<Arc<eventpro_graph::EventBatch>> {
        batched("{ mode: fixed_time, batch_us: 5000, sample_events: 0 }", &ev)
            .into_iter()
            .map(|b| Arc::new(eventpro_graph::EventBatch { nominees: vec![Nominee { omega: rad_s(rpm), bracket: 5.0 }], ..(*b).clone() }))
            .collect()
    };
    let params = "{ blades: 2, rpm_range: [500, 6000], min_interval_us: 0, verify_first: false }";
    let trusted = &cmax_speeds(params, &with(2000.0))[0];
    assert!((trusted.rpm - 2000.0).abs() < 400.0, "{trusted:?}");
    let scanned = &cmax_speeds(params, &with(9000.0))[0];
    assert!((scanned.rpm - 3000.0).abs() / 3000.0 < 1e-2, "{scanned:?}");
    assert!((cmax_speeds(params, &with(3000.0))[0].rpm - scanned.rpm).abs() < 1.0);
}

#[test]
fn adaptive_first_batch_waits_for_the_rim_travel() {
    // 3000 RPM on a 20 px disc: 400 px of rim travel is 20 rad, 63.7 ms. The first 8 bundles
    // (4 ms) only warm the tracked speed up; the first batch then grows to that travel.
    let ev = spinning_bar(3000.0, 150_000);
    let first_span = |params: &str| {
        let b = batched(params, &ev);
        (b[0].t_end_us - b[0].t_start_us, b[0].prior_omega)
    };
    let (span, prior) = first_span("{ bundle_us: 500, max_bundles: 8, min_rim_travel_px: 400, sample_events: 0 }");
    assert!((63_500..=66_000).contains(&span), "first batch {span} us");
    // The warm-up speed is no prior: the first full batch is searched over the whole range,
    // and what that scan nominated goes with the batch (3000 RPM among it); a batch
    // searched about a prior carries none.
    assert_eq!(prior, None);
    let b = batched("{ bundle_us: 500, max_bundles: 8, min_rim_travel_px: 400, sample_events: 0 }", &ev);
    let omega = 3000.0 * std::f64::consts::TAU / 60.0;
    assert!(b[0].nominees.iter().any(|n| (n.omega - omega).abs() <= n.bracket), "{:?}", b[0].nominees);
    assert!(b.len() > 1 && b[1..].iter().all(|b| b.prior_omega.is_some() && b.nominees.is_empty()));
    let (span, _) = first_span("{ bundle_us: 500, max_bundles: 8, sample_events: 0 }");
    assert_eq!(span, 4000, "without a rim travel the first batch is the bundle cap");
    // A warm-up of 40 bundles: the tracked speed comes from 20 ms, and the first batch
    // still ends at the rim travel.
    let (span, _) = first_span("{ bundle_us: 500, max_bundles: 8, warm_up_bundles: 40, min_rim_travel_px: 400, sample_events: 0 }");
    assert!((63_500..=66_000).contains(&span), "first batch after a 20 ms warm-up: {span} us");
    // After it, a batch closes at β = 8 bundles once its rim has travelled 100 px (15.9 ms
    // on this disc): here the rim travel decides, not the cap.
    let b = batched("{ bundle_us: 500, max_bundles: 8, warm_up_bundles: 40, min_rim_travel_px: 100, sample_events: 0 }", &ev);
    let spans: Vec<i64> = b.iter().skip(1).map(|b| b.t_end_us - b.t_start_us).collect();
    assert!(spans.iter().all(|&s| (15_500..=17_000).contains(&s)), "100 px of rim travel is 15.9 ms: {spans:?}");
}

#[test]
fn adaptive_speed_measured_about_a_circle_is_no_prior_once_the_disc_is_an_ellipse() {
    // The segmentation's disc is a circle for the first 30 ms, then a known ellipse, then
    // (its fits disagreeing) a circle again and again the ellipse: the batch that closes as
    // the first change arrives is searched over the whole range, every other after the first
    // near the tracked speed.
    let ev = spinning_bar(3000.0, 90_000);
    let part = |from: i64, to: i64| -> Vec<(i64, u16, u16, u8)> { ev.iter().filter(|e| (from..to).contains(&e.0)).copied().collect() };
    let with_disc = |part: &[(i64, u16, u16, u8)], disc: eventpro_graph::events::Disc| {
        let Message::Propeller(m) = propeller_events(0, part) else { unreachable!() };
        Message::Propeller(Arc::new(eventpro_graph::PropellerEvents { disc, ..(*m).clone() }))
    };
    let circle = eventpro_graph::events::Disc::circle(32.0, 24.0, 20.0);
    let ellipse = eventpro_graph::events::Disc { axis_ratio: 0.9, ..circle };
    let batched_with = |discs: [eventpro_graph::events::Disc; 4]| {
        let mut op = build("batch.adaptive", "{ bundle_us: 500, max_bundles: 8, sample_events: 0 }");
        let input = [(0, 30_000), (30_000, 50_000), (50_000, 70_000), (70_000, 90_000)]
            .iter()
            .zip(discs)
            .map(|(&(from, to), disc)| (0, with_disc(&part(from, to), disc)))
            .collect();
        let b = batches(&drive(op.as_mut(), input));
        b.iter().map(|b| (b.t_start_us, b.t_end_us, b.prior_omega.is_some())).collect::<Vec<_>>()
    };
    let priors = batched_with([circle, ellipse, circle, ellipse]);
    // Without a prior: the first batch, and the one that closed as the ellipse arrived
    // (the bundle that its first events completed, a bundle before 30 ms).
    let unprimed: Vec<_> = priors.iter().filter(|p| !p.2).map(|p| (p.0, p.1)).collect();
    assert_eq!(unprimed.len(), 2, "{priors:?}");
    assert!(unprimed[0].0 == 0 && (29_000..=31_000).contains(&unprimed[1].1), "{unprimed:?}");
    assert!(priors.last().is_some_and(|p| p.2 && p.1 > 80_000), "{priors:?}");
    // A disc that stays a circle keeps its tracked speed throughout.
    let priors = batched_with([circle; 4]);
    assert!(priors[1..].iter().all(|p| p.2), "{priors:?}");
}

#[test]
fn sampling_keeps_more_events_of_a_larger_disc() {
    // A 20 px disc: 50 events per px of radius are 1000 events, more than sample_events.
    let ev = spinning_bar(3000.0, 20_000);
    let kept = |params: &str| batched(params, &ev)[0].events.len();
    assert_eq!(kept("{ mode: fixed_time, batch_us: 10000, sample_events: 500 }"), 500);
    assert_eq!(kept("{ mode: fixed_time, batch_us: 10000, sample_events: 500, sample_events_per_radius_px: 50 }"), 1000);
    assert_eq!(kept("{ mode: fixed_time, batch_us: 10000, sample_events: 500, sample_events_per_radius_px: 10 }"), 500);
}

fn propeller_events(id: u32, ts: &[(i64, u16, u16, u8)]) -> Message {
    let Message::Events(e) = events(ts) else { unreachable!() };
    Message::Propeller(Arc::new(eventpro_graph::PropellerEvents {
        propeller: id,
        disc: eventpro_graph::events::Disc::circle(32.0, 24.0, 20.0),
        shape_settled: true,
        sensor: SENSOR,
        events: e.events.clone(),
        t_end_us: e.t_end_us,
    }))
}

#[test]
fn kmeans_infers_three_discs_and_loses_no_event() {
    // Three filled 6 px discs, one event each per 10 us over 40 ms (points drawn by a fixed
    // LCG): `propellers: auto` holds 20 ms of them, infers K = 3, then clusters every event.
    let centres = [(12.0, 12.0), (40.0, 14.0), (26.0, 36.0)];
    let mut state = 12345u64;
    let mut next = || {
        state = state.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut ev = Vec::new();
    for t in (0..40_000i64).step_by(10) {
        for (j, &(cx, cy)) in centres.iter().enumerate() {
            let (r, a) = (6.0 * next().sqrt(), std::f64::consts::TAU * next());
            ev.push((t + j as i64, (cx + r * a.cos()).round() as u16, (cy + r * a.sin()).round() as u16, (t / 10 % 2) as u8));
        }
    }
    let mut op = build("segment.kmeans", "{ propellers: auto, window_us: 2000 }");
    let out = drive(op.as_mut(), vec![(0, events(&ev))]);
    let msgs: Vec<_> = out.iter().filter_map(|(_, m)| if let Message::Propeller(p) = m { Some(p.clone()) } else { None }).collect();
    let ids: std::collections::BTreeSet<u32> = msgs.iter().map(|m| m.propeller).collect();
    assert_eq!(ids.into_iter().collect::<Vec<_>>(), vec![0, 1, 2]);
    assert_eq!(msgs.iter().map(|m| m.events.len()).sum::<usize>(), ev.len(), "every event clustered");
    for m in &msgs {
        assert!(centres.iter().any(|&(cx, cy)| (m.disc.cx - cx).hypot(m.disc.cy - cy) < 1.0), "centre {:?}", (m.disc.cx, m.disc.cy));
    }
    // A bad K is named with its range.
    let spec = eventpro_operators::registry().get("segment.kmeans").expect("op");
    let yaml = Yaml::parse("{ propellers: 17 }", "test").expect("yaml");
    let ctx = PrepareContext { base_dir: ".".into(), params: yaml.clone() };
    let problems = (spec.prepare)(&yaml, &ctx).err().expect("rejected");
    assert!(format!("{problems:?}").contains("propellers"), "{problems:?}");
}

#[test]
fn kmeans_finds_two_centres_and_keeps_their_ids() {
    let mut op = build("segment.kmeans", "{ propellers: 2, window_us: 1000, centre_smoothing: 0 }");
    let mut ev = Vec::new();
    for w in 0..3i64 {
        for i in 0..40i64 {
            let a = i as f64 * 0.3;
            ev.push((w * 1000 + i * 20, (10.0 + 3.0 * a.cos()).round() as u16, (10.0 + 3.0 * a.sin()).round() as u16, (i % 2) as u8));
            ev.push((w * 1000 + i * 20 + 1, (50.0 + 3.0 * a.cos()).round() as u16, (30.0 + 3.0 * a.sin()).round() as u16, (i % 2) as u8));
        }
    }
    let out = drive(op.as_mut(), vec![(0, events(&ev))]);
    let msgs: Vec<_> = out.iter().filter_map(|(_, m)| if let Message::Propeller(p) = m { Some(p.clone()) } else { None }).collect();
    assert_eq!(msgs.len(), 6, "two propellers, three windows");
    for w in msgs.chunks(2) {
        let (a, b) = (&w[0], &w[1]);
        assert_eq!((a.propeller, b.propeller), (0, 1));
        assert_eq!(a.events.len() + b.events.len(), 80);
        // Ids stay with their blobs.
        assert!((a.disc.cx - msgs[0].disc.cx).abs() < 0.5 && (b.disc.cx - msgs[1].disc.cx).abs() < 0.5);
        assert!((a.disc.cx - 10.0).abs() < 1.0 || (a.disc.cx - 50.0).abs() < 1.0, "{}", a.disc.cx);
        assert!(a.disc.radius > 2.0 && a.disc.radius < 4.5, "{}", a.disc.radius);
    }
}

#[test]
fn kmeans_ignores_isolated_noise_events() {
    // One dense ring of events and three isolated events far away in each window: the centre
    // stays on the ring and the stray events join no propeller.
    let mut op = build("segment.kmeans", "{ propellers: 1, window_us: 1000, centre_smoothing: 0 }");
    let mut ev = Vec::new();
    for w in 0..2i64 {
        for i in 0..200i64 {
            let a = i as f64 * 0.7;
            let r = 2.0 + (i % 5) as f64;
            ev.push((w * 1000 + i * 4, (30.0 + r * a.cos()).round() as u16, (20.0 + r * a.sin()).round() as u16, (i % 2) as u8));
        }
        for (k, (x, y)) in [(1u16, 1u16), (62, 46), (60, 2)].into_iter().enumerate() {
            ev.push((w * 1000 + 900 + k as i64, x, y, 1));
        }
    }
    ev.sort();
    let out = drive(op.as_mut(), vec![(0, events(&ev))]);
    let msgs: Vec<_> = out.iter().filter_map(|(_, m)| if let Message::Propeller(p) = m { Some(p.clone()) } else { None }).collect();
    assert_eq!(msgs.len(), 2);
    for m in msgs {
        assert_eq!(m.events.len(), 200, "the stray events are dropped");
        assert!((m.disc.cx - 30.0).abs() < 0.3 && (m.disc.cy - 20.0).abs() < 0.3, "{:?}", m.disc);
    }
}

#[test]
fn kmeans_fits_the_ellipse_of_an_oblique_disc() {
    // Events over a disc of radius 20 squashed to half height and turned 30 degrees, spread
    // over 60 ms: after a quarter of the shape memory the fit reports axis ratio ~0.5.
    let mut op = build("segment.kmeans", "{ propellers: 1, window_us: 2000, shape_memory_us: 40000 }");
    let (s, c) = (30f64.to_radians()).sin_cos();
    let mut ev = Vec::new();
    for i in 0..60_000i64 {
        // A deterministic low-discrepancy fill of the unit disc.
        let (u, v) = ((i as f64 * 0.618_034) % 1.0, (i as f64 * 0.754_877_7) % 1.0);
        let (r, a) = (20.0 * u.sqrt(), std::f64::consts::TAU * v);
        let (px, py) = (r * a.cos(), 0.5 * r * a.sin());
        ev.push((i, (32.0 + px * c - py * s).round() as u16, (24.0 + px * s + py * c).round() as u16, (i % 2) as u8));
    }
    let out = drive(op.as_mut(), vec![(0, events(&ev))]);
    let last =
        out.iter().filter_map(|(_, m)| if let Message::Propeller(p) = m { Some(p.clone()) } else { None }).next_back().expect("messages");
    let d = last.disc;
    assert!((d.axis_ratio - 0.5).abs() < 0.05, "{d:?}");
    assert!((d.major_angle_rad - 30f64.to_radians()).abs() < 0.05, "{d:?}");
    assert!((d.radius - 20.0).abs() < 2.0, "{d:?}");
}

/// The batches `batch.adaptive` with `params` makes of one propeller's events `ev`.
fn batched(params: &str, ev: &[(i64, u16, u16, u8)]) -> Vec<Arc<eventpro_graph::EventBatch>> {
    let mut op = build("batch.adaptive", params);
    batches(&drive(op.as_mut(), vec![(0, propeller_events(0, ev))]))
}

fn batches(out: &[(usize, Message)]) -> Vec<Arc<eventpro_graph::EventBatch>> {
    out.iter().filter_map(|(_, m)| if let Message::Batch(b) = m { Some(b.clone()) } else { None }).collect()
}

#[test]
fn fixed_batches_cut_at_exact_boundaries() {
    let ev: Vec<_> = (0..100i64).map(|i| (i * 100, 30 + (i % 5) as u16, 20, (i % 2) as u8)).collect();
    let b = batched("{ mode: fixed_time, batch_us: 3000, sample_events: 0 }", &ev);
    let spans: Vec<(i64, i64, usize)> = b.iter().map(|b| (b.t_start_us, b.t_end_us, b.events.len())).collect();
    // The last 900 us are under half a batch: no sliver batch at the end.
    assert_eq!(spans, [(0, 3000, 30), (3000, 6000, 30), (6000, 9000, 30)]);
    let b = batched("{ mode: fixed_count, batch_events: 40, sample_events: 0 }", &ev);
    assert_eq!(b.iter().map(|b| b.events.len()).collect::<Vec<_>>(), vec![40, 40, 20]);
    // Downsampling keeps exactly the target.
    let b = batched("{ mode: fixed_count, batch_events: 100, sample_events: 50 }", &ev);
    assert_eq!((b[0].events.len(), b[0].events_total), (50, 100));
    // Presampling to 1 x 50: the 100 events are thinned to every second one first.
    let b = batched("{ mode: fixed_count, batch_events: 100, sample_events: 50, presample_factor: 1 }", &ev);
    assert_eq!((b[0].events.len(), b[0].events_total), (50, 100));
    assert!(b[0].events.t.iter().all(|t| t % 200 == 0), "only the even events: {:?}", b[0].events.t);
}

#[test]
fn speed_error_interpolates_truth_and_matches_the_nearest_propeller() {
    let mut op = build("metrics.speed_error", "{}");
    let truth = |t_us: i64, propeller: u32, rpm: f64, cx: f64| eventpro_graph::PropellerTruth {
        propeller,
        t_us,
        rpm,
        phase_rad: 0.0,
        cx,
        cy: 10.0,
        radius_px: 5.0,
        radius_minor_px: 5.0,
        blades: 2,
        direction: 1,
    };
    let t = Message::Truth(Arc::new(eventpro_graph::TruthMsg {
        samples: vec![truth(0, 0, 1000.0, 10.0), truth(0, 1, 5000.0, 80.0), truth(1000, 0, 2000.0, 10.0), truth(1000, 1, 5000.0, 80.0)],
        t_us: 1000,
    }));
    let est = |propeller: u32, t_us: i64, rpm: f64, cx: f64| eventpro_graph::SpeedEstimate {
        propeller,
        t_us,
        t_start_us: t_us - 400,
        rpm,
        direction: 1,
        cx,
        cy: 10.0,
        method: "cmax".into(),
        batch_events: 10,
        objective: 1.0,
        latency_us: 1.0,
        compute_us: 1.0,
    };
    // Segment ids are swapped relative to the truth's: matching goes by centre.
    let e = Message::Speed(Arc::new(eventpro_graph::SpeedMsg {
        estimates: vec![est(1, 500, 1515.0, 11.0), est(0, 500, 4950.0, 79.0)],
        t_us: 500,
    }));
    let out = drive(op.as_mut(), vec![(1, t.clone()), (0, e.clone())]);
    let rows = out[0].1.rows().expect("rows");
    let Some(ColumnData::OptF64(truth)) = rows.table.column("rpm_truth") else { panic!("rpm_truth") };
    assert_eq!(truth, &vec![Some(1500.0), Some(5000.0)]);
    let Some(ColumnData::OptF64(rel)) = rows.table.column("rel_error") else { panic!("rel_error") };
    assert!((rel[0].unwrap_or(0.0) - 0.01).abs() < 1e-12 && (rel[1].unwrap_or(0.0) - 0.01).abs() < 1e-12, "{rel:?}");
    // Against the truth's mean over the batch (100-500 us of a 1000 -> 2000 RPM ramp: 1300).
    let mut op = build("metrics.speed_error", "{ truth_at: batch_mean }");
    let out = drive(op.as_mut(), vec![(1, t.clone()), (0, e.clone())]);
    let rows = out[0].1.rows().expect("rows");
    let Some(ColumnData::OptF64(truth)) = rows.table.column("rpm_truth") else { panic!("rpm_truth") };
    assert!((truth[0].unwrap_or(0.0) - 1300.0).abs() < 1e-9 && truth[1] == Some(5000.0), "{truth:?}");
    let Some(ColumnData::I64(starts)) = rows.table.column("t_start_us") else { panic!("t_start_us") };
    assert_eq!(starts, &vec![100, 100]);
}

#[test]
fn adaptive_with_an_infinite_budget_is_one_fixed_batch() {
    // Oracle: when neither consistency nor the bundle cap can close a batch, the adaptive
    // batcher yields exactly the single batch a long fixed-time batcher yields.
    let ev: Vec<_> = (0..400i64).map(|i| (i * 97, 20 + (i % 23) as u16, 10 + (i % 17) as u16, (i % 2) as u8)).collect();
    let a = batched("{ mode: adaptive, bundle_us: 1000, delta: 1e12, max_bundles: 1000, sample_events: 0 }", &ev);
    // The threshold's old name (the paper's λ is the rate, δ the threshold) still reads.
    let _ = build("batch.adaptive", "{ lambda: 0.5 }");
    // 60 ms: longer than the 38.7 ms stream, and the stream is over half of it.
    let f = batched("{ mode: fixed_time, batch_us: 60000, sample_events: 0 }", &ev);
    assert_eq!((a.len(), f.len()), (1, 1));
    assert_eq!(a[0].events, f[0].events);
    assert_eq!(a[0].events.len(), 400);
}

// Moved from `#[cfg(test)]` modules of eventpro-operators, which has no lib test target
// (one integration binary), so they never ran there.

#[test]
fn propeller_counts_and_auto_parse_and_zero_says_what_to_write() {
    use eventpro_operators::segment::count::PropellerCount;
    assert_eq!("auto".parse(), Ok(PropellerCount::Auto));
    assert_eq!("6".parse(), Ok(PropellerCount::Fixed(6)));
    assert!("0".parse::<PropellerCount>().is_err_and(|e| e.contains("write `auto`")));
    assert!("17".parse::<PropellerCount>().is_err_and(|e| e.contains("1 to 16")));
    assert!("six".parse::<PropellerCount>().is_err_and(|e| e.contains("`six`")));
    assert_eq!(serde_json::from_str::<PropellerCount>("4").ok(), Some(PropellerCount::Fixed(4)));
    assert_eq!(serde_json::from_str::<PropellerCount>("\"auto\"").ok(), Some(PropellerCount::Auto));
    assert_eq!(serde_json::to_string(&PropellerCount::Auto).ok().as_deref(), Some("\"auto\""));
    assert_eq!(PropellerCount::Fixed(3).to_string(), "3");
}

#[test]
fn the_batch_mean_integrates_between_truth_samples_and_holds_beyond_them() {
    use eventpro_operators::metrics::speed_error::mean_truth;
    // 1000 RPM at 0 us rising to 2000 at 200, then held: over 100..300, (1500 + 2000) / 2
    // for 100 us and 2000 for 100 us.
    let s = [(0, 1000.0, 0.0, 0.0), (200, 2000.0, 0.0, 0.0), (400, 2000.0, 0.0, 0.0)];
    assert!((mean_truth(&s, 100, 300).unwrap_or(0.0) - 1875.0).abs() < 1e-9);
    // Before the first sample the truth is held: -200..0 is 1000 throughout.
    assert!((mean_truth(&s, -200, 0).unwrap_or(0.0) - 1000.0).abs() < 1e-9);
    // An empty span is the truth at its end.
    assert_eq!(mean_truth(&s, 300, 300), Some(2000.0));
    assert_eq!(mean_truth(&[], 0, 10), None);
}

#[test]
fn event_frame_draws_last_events_and_encodes_them_as_the_palettes_colours() {
    use eventpro_operators::sinks::event_frame::{EventFrame, NO_EVENT, OFF_CLASS, ON_CLASS, PALETTE};
    // 7 columns: a row is one whole byte of four pixels and a partial one of three.
    let mut frame = EventFrame::new(7, 3).expect("a non-empty frame");
    assert!(EventFrame::new(0, 3).is_none());
    // (x, y, p): (6, 2) goes ON then OFF (the last event wins), two events fall outside.
    let events = [(0u16, 0u16, 1u8), (3, 0, 0), (6, 2, 1), (6, 2, 0), (4, 1, 1), (7, 0, 1), (0, 3, 1)];
    let (x, y, p): (Vec<u16>, Vec<u16>, Vec<u8>) =
        (events.iter().map(|e| e.0).collect(), events.iter().map(|e| e.1).collect(), events.iter().map(|e| e.2).collect());
    frame.draw(&x, &y, &p);
    let mut expected = [[NO_EVENT; 7]; 3];
    expected[0][0] = ON_CLASS;
    expected[0][3] = OFF_CLASS;
    expected[2][6] = OFF_CLASS;
    expected[1][4] = ON_CLASS;
    for (row, classes) in expected.iter().enumerate() {
        for (col, &class) in classes.iter().enumerate() {
            assert_eq!(frame.class_at(col as u32, row as u32), class, "pixel ({col}, {row})");
        }
    }
    let png_bytes = frame.encode_png_and_clear().expect("encodes");
    let mut decoder = png::Decoder::new(std::io::Cursor::new(png_bytes));
    decoder.set_transformations(png::Transformations::EXPAND);
    let mut reader = decoder.read_info().expect("a PNG");
    let mut rgb = vec![0; reader.output_buffer_size().expect("size")];
    let info = reader.next_frame(&mut rgb).expect("a frame");
    assert_eq!((info.width, info.height, info.color_type), (7, 3, png::ColorType::Rgb));
    for (row, classes) in expected.iter().enumerate() {
        for (col, &class) in classes.iter().enumerate() {
            let at = (row * 7 + col) * 3;
            assert_eq!(rgb[at..at + 3], PALETTE[class as usize], "pixel ({col}, {row})");
        }
    }
    // Encoding leaves the frame empty for the next window.
    assert!((0..3).all(|row| (0..7).all(|col| frame.class_at(col, row) == NO_EVENT)));
}

#[test]
fn file_source_lengthens_packets_to_min_packet_us_and_loses_no_event() {
    let dir = crate::support::temp_dir("file_source_packets");
    let csv = dir.join("ramp.csv");
    // 40 events 1 µs apart, then 10 events 100 µs apart.
    let times: Vec<i64> = (0..40).chain((1..=10).map(|k| 39 + 100 * k)).collect();
    let body: String = times.iter().map(|t| format!("{t},1,2,1\n")).collect();
    std::fs::write(&csv, format!("t,x,y,p\n{body}")).expect("write csv");
    let packets = |params: &str| -> Vec<Vec<i64>> {
        let mut op = build("source.file", &format!("{{ path: {}, sensor: [4, 4], {params} }}", csv.display()));
        let mut out = Outputs::new(Arc::new(AtomicBool::new(false)));
        let mut packets = Vec::new();
        while op.produce(&mut out).expect("produce") {
            packets.extend(out.take().into_iter().map(|(_, m)| m.events().expect("events").events.t.clone()));
        }
        packets
    };
    // Reads of 4 until a packet spans 10 µs: 12 events (0-11), three times; then 36-39 span
    // 3 µs and take the sparse tail's first read (8 events); then 4 and the last 2.
    let lengthened = packets("packet_events: 4, min_packet_us: 10, max_packet_events: 64");
    let sizes: Vec<usize> = lengthened.iter().map(Vec::len).collect();
    assert_eq!(sizes, [12, 12, 12, 8, 4, 2], "{lengthened:?}");
    assert_eq!(lengthened.concat(), times);
    // max_packet_events caps it; min_packet_us 0 keeps packets of packet_events.
    let capped = packets("packet_events: 4, min_packet_us: 10, max_packet_events: 8");
    assert!(capped.iter().all(|p| p.len() <= 8) && capped.concat() == times, "{capped:?}");
    let plain = packets("packet_events: 4, min_packet_us: 0");
    assert!(plain.iter().all(|p| p.len() == 4 || p.len() == times.len() % 4), "{plain:?}");
    assert_eq!(plain.concat(), times);
}

#[test]
fn file_source_refuses_a_packet_cap_below_the_packet_size() {
    let spec = eventpro_operators::registry().get("source.file").expect("op");
    let yaml = Yaml::parse("{ path: Cargo.toml, format: csv, packet_events: 100, max_packet_events: 10 }", "test").expect("yaml");
    let ctx = PrepareContext { base_dir: ".".into(), params: yaml.clone() };
    let problems = (spec.prepare)(&yaml, &ctx).err().expect("refused");
    let said = format!("{problems:?}");
    assert!(said.contains("max_packet_events") && said.contains("10") && said.contains("packet_events (100)"), "{said}");
}

//! Known-answer tests per operator: synthetic input, exact expected output.

use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use eventpro_events::{EventPacket, SensorSize};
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
    let mut p = EventPacket::default();
    for &(t, x, y, pol) in ts {
        p.push(t, x, y, pol);
    }
    let t_end_us = p.last_t().unwrap_or(0);
    Message::Events(Arc::new(EventMsg { sensor: SENSOR, events: p, t_end_us }))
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
    let kept: Vec<_> = out.iter().filter(|(port, _)| *port == 0).map(|(_, m)| m.events().expect("events").events.clone()).collect();
    assert_eq!(kept[0].len(), 6, "cell A only");
    assert!(kept[0].x.iter().all(|&x| x == 1));
    assert_eq!(u64_col(&out, "dropped_count"), vec![1, 0]);
    assert_eq!(u64_col(&out, "dropped_polarity"), vec![6, 1]);
}

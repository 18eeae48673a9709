//! Known-answer and statistics tests of the simulator.

use eventpro_events::EventPacket;

use crate::config::{Rain, SceneKind, SimParams};
use crate::simulator::{Simulator, TruthSample};

fn params(f: impl FnOnce(&mut SimParams)) -> SimParams {
    let mut p = SimParams::defaults().expect("defaults");
    p.duration_s = 0.05;
    f(&mut p);
    p
}

/// A noiseless sensor: no mismatch, jitter, latency, background, hot pixels.
fn noiseless(p: &mut SimParams) {
    p.threshold_mismatch = 0.0;
    p.jitter_us = 0.0;
    p.latency_us = 0.0;
    p.background_rate_hz = 0.0;
    p.hot_pixel_fraction = 0.0;
    p.refractory_us = 0.0;
}

fn run(p: &SimParams, seed: u64) -> (EventPacket, Vec<TruthSample>, Simulator) {
    let r = p.resolved(|x| x.to_path_buf()).unwrap_or_else(|e| panic!("{e:?}"));
    let mut sim = Simulator::new(r, seed).expect("simulator");
    let mut ev = EventPacket::default();
    let mut truth = Vec::new();
    while sim.step(&mut ev, &mut truth) {}
    (ev, truth, sim)
}

#[test]
fn events_are_time_ordered_and_in_bounds() {
    let p = params(|p| p.scene = SceneKind::Drone);
    let (ev, truth, sim) = run(&p, 3);
    assert!(ev.len() > 10_000, "{}", ev.len());
    assert!(ev.t.windows(2).all(|w| w[0] <= w[1]));
    let s = sim.sensor();
    assert!(ev.x.iter().all(|&x| (x as u32) < s.width) && ev.y.iter().all(|&y| (y as u32) < s.height));
    assert_eq!(truth.len(), 50 * 6);
}

#[test]
fn noiseless_events_lie_on_blade_edges_at_the_truth_phase() {
    let p = params(|p| {
        noiseless(p);
        p.rpm = 3000.0;
    });
    let (ev, truth, sim) = run(&p, 1);
    let scene = sim.scene();
    let rotor = &scene.rotors[0];
    let w = 3000.0 * std::f64::consts::TAU / 60.0;
    let period = std::f64::consts::TAU / scene.blades as f64;
    let sy = scene.scale * scene.cos_tilt;
    let mut worst: f64 = 0.0;
    for i in 0..ev.len() {
        let t = ev.t[i] as f64;
        let (du, dv) = (ev.x[i] as f64 - rotor.centre[0], ev.y[i] as f64 - rotor.centre[1]);
        let (px, py) = (du / scene.scale, dv / sy);
        let r = px.hypot(py);
        let theta = py.atan2(px);
        // Blade angle at t from the truth phase at 0 and the constant speed.
        let phase = truth[0].phase_rad + rotor.direction as f64 * w * t * 1e-6;
        let hw = scene.half_width(r);
        let dphi = (theta.sin().abs() / scene.scale + theta.cos().abs() / sy) / r;
        // Distance (rad) to the nearest blade edge, modulo the blade period.
        let rel = (theta - phase).rem_euclid(period);
        let d = [rel - hw, rel - (period - hw)].iter().map(|x| x.abs()).fold(f64::INFINITY, f64::min);
        // Within the pixel footprint plus the 1 us timestamp quantisation.
        let tol = dphi + w * 1e-6;
        worst = worst.max(d / tol);
    }
    assert!(worst <= 1.0, "an event is {worst} pixel footprints from a blade edge");
    assert!(ev.len() > 1000);
}

/// For each event of a noiseless run: +1 when it lies on a leading blade edge (the pixel is
/// being entered), -1 on a trailing edge.
fn edge_sides(ev: &EventPacket, truth: &[TruthSample], sim: &Simulator, rpm: f64) -> Vec<i8> {
    let scene = sim.scene();
    let rotor = &scene.rotors[0];
    let dir = rotor.direction as f64;
    let w = rpm * std::f64::consts::TAU / 60.0;
    let period = std::f64::consts::TAU / scene.blades as f64;
    let sy = scene.scale * scene.cos_tilt;
    (0..ev.len())
        .map(|i| {
            let (px, py) = ((ev.x[i] as f64 - rotor.centre[0]) / scene.scale, (ev.y[i] as f64 - rotor.centre[1]) / sy);
            let theta = py.atan2(px);
            let phase = truth[0].phase_rad + dir * w * ev.t[i] as f64 * 1e-6;
            // In the rotation sense, the leading edge is ahead of the blade centre.
            let rel = (dir * (theta - phase)).rem_euclid(period);
            if rel < period / 2.0 { 1 } else { -1 }
        })
        .collect()
}

#[test]
fn on_off_follow_the_contrast_sign() {
    for (contrast, leading_polarity) in [(-0.9, 0u8), (0.9, 1u8)] {
        for direction in [1i8, -1] {
            let p = params(|p| {
                noiseless(p);
                p.blade_contrast = contrast;
                p.direction = direction;
            });
            let (ev, truth, sim) = run(&p, 1);
            let sides = edge_sides(&ev, &truth, &sim, p.rpm);
            let wrong = sides.iter().zip(&ev.p).filter(|(s, pol)| (**s == 1) != (**pol == leading_polarity)).count();
            assert_eq!(wrong, 0, "contrast {contrast}, direction {direction}: {wrong} of {} events with the wrong polarity", ev.len());
            let on = ev.on_count() as f64 / ev.len() as f64;
            assert!((on - 0.5).abs() < 0.02, "{on}");
        }
    }
}

#[test]
fn rate_scales_with_speed_blades_and_edge_length() {
    let count = |f: &dyn Fn(&mut SimParams)| {
        let p = params(|p| {
            noiseless(p);
            p.duration_s = 0.1;
            f(p);
        });
        run(&p, 1).0.len() as f64
    };
    let base = count(&|_| {});
    let fast = count(&|p| p.rpm = 6000.0);
    let three = count(&|p| p.blades = 3);
    let big = count(&|p| p.radius_m = Some(0.127));
    assert!((fast / base - 2.0).abs() < 0.05, "speed x2 -> {:.3}", fast / base);
    assert!((three / base - 1.5).abs() < 0.05, "blades 2->3 -> {:.3}", three / base);
    // Edge pixels per crossing scale with the area swept: radius x2 -> about x4 pixels.
    assert!((big / base - 4.0).abs() < 0.3, "radius x2 -> {:.3}", big / base);
}

#[test]
fn noise_matches_its_parameters() {
    let p = params(|p| {
        noiseless(p);
        p.rpm = 0.0;
        p.duration_s = 0.5;
        p.background_rate_hz = 2.0;
        p.camera.width = 320;
        p.camera.height = 240;
    });
    let (ev, _, _) = run(&p, 7);
    let expected: f64 = 2.0 * 320.0 * 240.0 * 0.5;
    let sigma = expected.sqrt();
    assert!((ev.len() as f64 - expected).abs() < 4.0 * sigma, "background: {} vs {expected}", ev.len());

    let p = params(|p| {
        noiseless(p);
        p.rpm = 0.0;
        p.duration_s = 0.5;
        p.hot_pixel_fraction = 0.01;
        p.hot_pixel_rate_hz = 500.0;
        p.camera.width = 320;
        p.camera.height = 240;
    });
    let (ev, _, sim) = run(&p, 7);
    // At the default 1000 lux the illumination factor is 1.
    let hot = sim.hot_pixel_count() as f64;
    let expected = hot * 500.0 * 0.5;
    assert!(hot > 700.0);
    assert!((ev.len() as f64 - expected).abs() < 4.0 * expected.sqrt(), "hot: {} vs {expected}", ev.len());
}

#[test]
fn dim_light_adds_background_and_latency() {
    let at = |lux: f64| {
        let p = params(|p| {
            p.lux = lux;
            p.rpm = 0.0;
            p.hot_pixel_fraction = 0.0;
        });
        run(&p, 2).0.len()
    };
    let (dim, bright) = (at(10.0), at(100_000.0));
    // sqrt(1000/10) / sqrt(1000/100000) = 100.
    assert!(dim as f64 / bright.max(1) as f64 > 30.0, "{dim} vs {bright}");
}

#[test]
fn same_seed_same_events_different_seed_different_noise() {
    let p = params(|p| {
        p.scene = SceneKind::Drone;
        p.rain = Rain::Moderate;
        p.flicker_hz = 100.0;
        p.drift_px_s = [30.0, -10.0];
    });
    let (a, ta, _) = run(&p, 11);
    let (b, tb, _) = run(&p, 11);
    assert!(a == b, "same seed, different events");
    assert!(ta == tb, "same seed, different truth");
    let (c, _, _) = run(&p, 12);
    assert!(a != c, "different seeds, same events");
}

#[test]
fn packet_size_does_not_change_events() {
    // The simulator has no packet size; the graph operator cuts its output. Stepping with a
    // fresh buffer each step and concatenating gives the same stream.
    let p = params(|p| p.scene = SceneKind::Drone);
    let (all, _, _) = run(&p, 5);
    let r = p.resolved(|x| x.to_path_buf()).expect("valid");
    let mut sim = Simulator::new(r, 5).expect("simulator");
    let mut joined = EventPacket::default();
    let mut truth = Vec::new();
    loop {
        let mut step = EventPacket::default();
        if !sim.step(&mut step, &mut truth) {
            break;
        }
        joined.extend_from(&step);
    }
    assert!(all == joined, "stepping changed the events");
}

#[test]
fn bad_params_are_all_reported() {
    let p = params(|p| {
        p.blades = 0;
        p.lux = f64::NAN;
        p.propellers = Some(5);
        p.scene = SceneKind::Drone;
    });
    let problems = p.resolved(|x| x.to_path_buf()).expect_err("invalid");
    let fields: Vec<&str> = problems.iter().map(|p| p.field.as_str()).collect();
    // The declared ranges first, in field order, then what depends on the scene.
    assert_eq!(fields, vec!["blades", "lux", "propellers"]);
}

#[test]
fn per_propeller_directions_reach_the_truth() {
    let p = params(|p| {
        p.scene = SceneKind::Drone;
        p.propellers = Some(4);
        p.direction_per_propeller = Some(vec![1, 1, -1, 1]);
        p.duration_s = 0.002;
    });
    let (_, truth, _) = run(&p, 1);
    let dirs: Vec<i8> = truth.iter().take(4).map(|t| t.direction).collect();
    assert_eq!(dirs, vec![1, 1, -1, 1]);
}

fn hovering_flight(p: &mut SimParams, altitude_m: f64) {
    let mut f = eventpro_flight::FlightParams {
        motions: vec![eventpro_flight::Motion::Hover],
        episodes_per_motion: 1,
        min_altitude_m: altitude_m,
        mass_variation: 0.0,
        thrust_variation: 0.0,
        ..eventpro_flight::FlightParams::default()
    };
    f.wind.speed_mps = 0.0;
    p.scene = SceneKind::Drone;
    p.vibration_px = Some(0.0);
    p.flight = Some(f);
}

#[test]
fn a_hovering_flight_puts_level_discs_where_the_pinhole_says() {
    let p = params(|p| {
        noiseless(p);
        hovering_flight(p, 10.0);
    });
    let (ev, truth, sim) = run(&p, 2);
    let focal = p.camera.focal_px();
    let mid = [p.camera.width as f64 / 2.0, p.camera.height as f64 / 2.0];
    let airframe = eventpro_flight::AirframeKind::DeliveryHex.airframe();
    let (arm_px, radius_px) = (0.243 * focal / 10.0, airframe.prop_radius_m * focal / 10.0);
    let first: Vec<&TruthSample> = truth.iter().filter(|t| t.t_us == 0).collect();
    assert_eq!(first.len(), 6);
    for t in &first {
        let d = (t.cx - mid[0]).hypot(t.cy - mid[1]);
        assert!((d - arm_px).abs() < 1e-6, "rotor {} at {d} px from the axis, expected {arm_px}", t.propeller);
        assert!((t.radius_px - radius_px).abs() < 1e-6 && (t.radius_minor_px - radius_px).abs() < 1e-6, "{t:?}");
        let spin = airframe.rotors[t.propeller as usize].yaw_sign;
        assert_eq!(t.direction, if spin > 0.0 { -1 } else { 1 }, "counter-clockwise from above is +1 seen from below");
        let hover_rpm = eventpro_flight::rpm(airframe.hover_omega(airframe.mass_kg, airframe.k_f));
        assert!((t.rpm - hover_rpm).abs() < 1.0, "{} vs {hover_rpm}", t.rpm);
    }
    // Every event lies on a disc (nothing else moves: no body edges in a steady hover).
    let on_disc = (0..ev.len()).all(|i| first.iter().any(|t| (ev.x[i] as f64 - t.cx).hypot(ev.y[i] as f64 - t.cy) <= t.radius_px + 1.5));
    assert!(on_disc && ev.len() > 10_000, "{} events", ev.len());
    assert!(sim.flight_warnings().is_empty());
}

#[test]
fn a_flight_below_the_camera_is_a_clear_error() {
    let mut p = params(|p| hovering_flight(p, 10.0));
    p.camera_position_m = [0.0, 0.0, 50.0];
    let r = p.resolved(|x| x.to_path_buf()).expect("valid");
    let Err(e) = Simulator::new(r, 1) else { panic!("the drone is below the camera") };
    assert!(e.contains("below the camera"), "{e}");
    let mut p = params(|p| hovering_flight(p, 10.0));
    p.scene = SceneKind::IndoorTestbed;
    p.propellers = Some(4);
    let problems = p.resolved(|x| x.to_path_buf()).expect_err("invalid");
    let fields: Vec<&str> = problems.iter().map(|x| x.field.as_str()).collect();
    assert!(fields.contains(&"flight") && fields.contains(&"propellers"), "{problems:?}");
}

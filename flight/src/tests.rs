//! Whole-flight checks: hover balance, control signs, step response, missions, determinism,
//! divergence.

use nalgebra::Vector3;

use crate::airframe::{AirframeKind, GRAVITY};
use crate::config::{FlightParams, MissionKind, WindParams};
use crate::control::{Controller, Setpoint};
use crate::dynamics::{State, Vehicle};
use crate::reference::Motion;
use crate::sim::{FlightError, FlightSim};

fn calm(kind: AirframeKind) -> FlightParams {
    FlightParams { airframe: kind, wind: WindParams { speed_mps: 0.0, ..WindParams::default() }, ..FlightParams::default() }
}

#[test]
fn hover_thrust_carries_the_weight() {
    for kind in AirframeKind::ALL {
        let params = FlightParams { motions: vec![Motion::Hover], episodes_per_motion: 1, hover_s: 6.0, ..calm(kind) };
        let (sim, out) = FlightSim::run(params.check().expect("valid"), 11).expect("flies");
        let v = sim.vehicle();
        let last = out.truth.last().expect("rows").state;
        let n = v.rotor_count();
        let thrust: f64 = last.rotor[..n].iter().map(|w| v.k_f * w * w).sum();
        let weight = v.mass_kg * GRAVITY;
        assert!((thrust / weight - 1.0).abs() < 0.005, "{}: thrust {thrust} vs weight {weight}", kind.name());
        let mean_rpm = last.rotor[..n].iter().map(|&w| crate::rpm(w)).sum::<f64>() / n as f64;
        println!("{}: hover {mean_rpm:.0} RPM (mass {:.3} kg)", kind.name(), v.mass_kg);
    }
}

fn hovering(kind: AirframeKind) -> (Vehicle, Controller, State) {
    let a = kind.airframe();
    let v = Vehicle::new(a.clone(), a.mass_kg, a.k_f, 1e-3);
    let c = Controller::new(&v);
    let s = State::at_rest(Vector3::new(0.0, 0.0, 10.0), 0.0, a.hover_omega(a.mass_kg, a.k_f), a.rotor_count(), false);
    (v, c, s)
}

#[test]
fn yaw_and_tilt_commands_move_the_right_rotors() {
    for kind in AirframeKind::ALL {
        let (v, mut c, s) = hovering(kind);
        let rotors = &v.airframe.rotors;
        let hold = Setpoint { p: s.p, ..Setpoint::default() };
        let base = c.command(&s, &hold);
        // Yaw left (counter-clockwise): rotors spinning clockwise (against it) speed up.
        let yaw = c.command(&s, &Setpoint { yaw: 0.2, ..hold });
        for (i, r) in rotors.iter().enumerate() {
            let up = yaw[i] > base[i];
            assert_eq!(up, r.yaw_sign > 0.0, "{} rotor {}: yaw", kind.name(), r.label);
        }
        // Forward (+x): the nose tilts down, so the rear rotors (far side of the tilt) speed up.
        let fwd = c.command(&s, &Setpoint { p: s.p + Vector3::new(0.5, 0.0, 0.0), ..hold });
        for (i, r) in rotors.iter().enumerate() {
            if r.position.x.abs() > 1e-9 {
                assert_eq!(fwd[i] > base[i], r.position.x < 0.0, "{} rotor {}: pitch", kind.name(), r.label);
            }
        }
        // Left (+y): rolls left, so the right rotors (y < 0) speed up.
        let left = c.command(&s, &Setpoint { p: s.p + Vector3::new(0.0, 0.5, 0.0), ..hold });
        for (i, r) in rotors.iter().enumerate() {
            if r.position.y.abs() > 1e-9 {
                assert_eq!(left[i] > base[i], r.position.y < 0.0, "{} rotor {}: roll", kind.name(), r.label);
            }
        }
    }
}

#[test]
fn step_response_settles() {
    for kind in AirframeKind::ALL {
        let (v, mut c, mut s) = hovering(kind);
        let target = Setpoint { p: s.p + Vector3::new(1.0, -1.0, 1.0), yaw: 0.5, ..Setpoint::default() };
        let mut cmd = c.command(&s, &target);
        let mut worst_late = 0.0f64;
        for k in 0..6000 {
            if k % 2 == 0 {
                cmd = c.command(&s, &target);
            }
            v.step_motors(&mut s.rotor, &cmd);
            v.step_body(&mut s, &Vector3::zeros(), 1e-3);
            if k >= 4000 {
                worst_late = worst_late.max((s.p - target.p).norm());
            }
        }
        assert!(worst_late < 0.02, "{}: still {worst_late} m off after 4 s", kind.name());
        assert!((s.yaw() - 0.5).abs() < 0.01, "{}: yaw {}", kind.name(), s.yaw());
    }
}

#[test]
fn vertical_mission_reaches_its_altitude_and_lands() {
    let params = FlightParams { mission: MissionKind::Vertical, altitude_m: 30.0, hover_s: 4.0, ..calm(AirframeKind::DeliveryHex) };
    let (sim, out) = FlightSim::run(params.check().expect("valid"), 2).expect("flies");
    let hover_seg = sim.plan.segments.iter().find(|s| s.motion == Motion::Hover && s.t_start_s > 1.0).expect("hover").clone();
    let at_altitude: Vec<f64> = out
        .truth
        .iter()
        .filter(|r| (r.t_us as f64) * 1e-6 > hover_seg.t_start_s + 1.0 && (r.t_us as f64) * 1e-6 < hover_seg.t_end_s)
        .map(|r| r.state.p.z)
        .collect();
    assert!(!at_altitude.is_empty());
    for z in &at_altitude {
        assert!((z - 30.0).abs() < 0.1, "hover altitude {z}");
    }
    let last = out.truth.last().expect("rows");
    assert!(last.state.on_ground && last.state.p.z == 0.0, "landed: {:?}", last.state.p);
    assert!(sim.warnings.is_empty(), "{:?}", sim.warnings);
}

#[test]
fn square_spiral_stays_near_its_reference() {
    for wind in [0.0, 2.0] {
        let params = FlightParams {
            mission: MissionKind::Spiral,
            altitude_m: 30.0,
            wind: WindParams { speed_mps: wind, ..WindParams::default() },
            ..FlightParams::default()
        };
        let (sim, out) = FlightSim::run(params.check().expect("valid"), 4).expect("flies");
        let worst = out.truth.iter().map(|r| (r.state.p - r.setpoint.p).norm()).fold(0.0, f64::max);
        let bound = if wind == 0.0 { 0.5 } else { 1.5 };
        assert!(worst < bound, "wind {wind}: {worst} m off the square spiral");
        let reach = out.truth.iter().map(|r| r.state.p.xy().norm()).fold(0.0, f64::max);
        assert!(reach > 30.0, "it flew the loops: {reach} m");
        assert!(sim.t_s() > 100.0);
    }
}

#[test]
fn same_seed_same_flight_other_seed_other_flight() {
    let params =
        FlightParams { episodes_per_motion: 1, wind: WindParams { speed_mps: 3.0, ..WindParams::default() }, ..FlightParams::default() };
    let run = |seed| FlightSim::run(params.clone().check().expect("valid"), seed).expect("flies").1;
    let (a, b, c) = (run(7), run(7), run(8));
    assert_eq!(a, b);
    assert_ne!(a.truth, c.truth);
}

#[test]
fn a_diverging_flight_stops_with_its_time_and_cause() {
    let mut config = calm(AirframeKind::Quad10in).check().expect("valid");
    config.airframe.inertia = Vector3::new(0.0, 0.0, 0.0);
    let Err(err) = FlightSim::run(config, 1) else { panic!("a zero inertia cannot fly") };
    let FlightError::Diverged { t_s, cause } = &err;
    assert!(*t_s < 1.0 && cause.contains("non-finite"), "{err}");
}

#[test]
fn moderate_motions_are_flown_without_saturation() {
    let params =
        FlightParams { episodes_per_motion: 2, wind: WindParams { speed_mps: 2.0, ..WindParams::default() }, ..FlightParams::default() };
    let (sim, out) = FlightSim::run(params.check().expect("valid"), 3).expect("flies");
    assert!(sim.warnings.is_empty(), "{:?}", sim.warnings);
    let worst = out.truth.iter().map(|r| (r.state.p - r.setpoint.p).norm()).fold(0.0, f64::max);
    assert!(worst < 1.5, "tracking {worst} m");
}

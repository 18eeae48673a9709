//! The flight simulator in the product: `eventpro flight`, `sim.flight`, `speed.measured`,
//! `source.ulog` on real PX4 logs, `sink.rerun_flight`.

use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use eventpro_graph::yaml::Yaml;
use eventpro_graph::{BuildContext, Message, Operator, Outputs, PrepareContext, SpeedEstimate, SpeedMsg};

use crate::support::{eventpro, read_lines, shared_data, temp_dir, text, verify_rrd};

fn header(path: &std::path::Path) -> String {
    read_lines(path).into_iter().next().unwrap_or_default()
}

#[test]
fn flight_writes_its_tables_and_a_3d_recording() {
    let out = temp_dir("flight");
    let o = eventpro(&[
        "flight",
        "--duration",
        "12",
        "--wind",
        "2",
        "--measured-distance",
        "30",
        "--seed",
        "3",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let run = out.join("flight/default");
    let tables = run.join("tables");
    assert_eq!(
        header(&tables.join("rotor_speeds.csv")).split(',').take(6).collect::<Vec<_>>(),
        ["trial", "propeller", "cx", "cy", "t_us", "rpm"]
    );
    let truth = header(&tables.join("flight_truth.csv"));
    for c in ["t_us", "x", "y", "z", "vx", "vy", "vz", "qw", "qx", "qy", "qz", "motion", "segment"] {
        assert!(truth.split(',').any(|h| h == c), "flight_truth lacks {c}: {truth}");
    }
    assert_eq!(header(&tables.join("gps.csv")), "trial,t_us,t_measured_us,x,y,z");
    assert_eq!(
        header(&tables.join("motions.csv")),
        "trial,segment,t_start_us,t_end_us,motion,speed_class,speed,unit,steady_start_us,steady_end_us"
    );
    // 12 s at 200 Hz, six rotors; GPS at 5 Hz delivered 120 ms late.
    assert_eq!(read_lines(&tables.join("rotor_speeds.csv")).len() - 1, 2401 * 6);
    let gps = read_lines(&tables.join("gps.csv")).len() - 1;
    assert!((59..=61).contains(&gps), "{gps} fixes");
    let measured = read_lines(&tables.join("measured_speeds.csv"));
    assert!(measured.len() > 6 * 12 * 5, "measured speeds at the 30 m update rate: {}", measured.len());
    assert!(measured[1].contains(",measured,"), "{}", measured[1]);
    let provenance = std::fs::read_to_string(run.join("provenance.json")).expect("provenance");
    for key in ["\"git_revision\"", "\"sim.flight\"", "\"delivery_hex\"", "\"warnings\""] {
        assert!(provenance.contains(key), "provenance lacks {key}");
    }
    assert!(text(&o).contains("nominal hover 6816 RPM"), "{}", text(&o));
    verify_rrd(&run.join("logs/flight.rrd"));
}

#[test]
fn flight_same_seed_same_tables() {
    let run = |seed: &str, name: &str| {
        let out = temp_dir(name);
        let o = eventpro(&[
            "flight",
            "--mission",
            "vertical",
            "--duration",
            "8",
            "--wind",
            "3",
            "--seed",
            seed,
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", text(&o));
        ["rotor_speeds", "flight_truth", "gps"].map(|t| std::fs::read(out.join(format!("flight/default/tables/{t}.csv"))).expect("table"))
    };
    let (a, b, c) = (run("5", "det-a"), run("5", "det-b"), run("6", "det-c"));
    assert!(a == b, "same seed, same tables");
    assert!(a[1] != c[1] && a[2] != c[2], "another seed, another flight");
}

#[test]
fn flight_rejects_bad_flags_and_unflyable_winds_warn() {
    let out = temp_dir("flight-bad");
    let o = eventpro(&["flight", "--mission", "loop", "--out", out.to_str().unwrap()]);
    assert!(!o.status.success() && text(&o).contains("--mission `loop`: expected motions, vertical or spiral"), "{}", text(&o));
    let o = eventpro(&["flight", "--wind=-1", "--out", out.to_str().unwrap()]);
    assert!(!o.status.success() && text(&o).contains("`wind.speed_mps`: -1 is out of range"), "{}", text(&o));
    let o = eventpro(&[
        "flight",
        "--airframe",
        "crazyflie2",
        "--mission",
        "vertical",
        "--wind",
        "12",
        "--duration",
        "6",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let provenance = std::fs::read_to_string(out.join("flight/default/provenance.json")).expect("provenance");
    assert!(provenance.contains("exceeds what crazyflie2 can hold"), "{provenance}");
}

fn measured(params: &str) -> Box<dyn Operator> {
    let spec = eventpro_operators::registry().get("speed.measured").expect("op");
    let yaml = Yaml::parse(params, "test").expect("yaml");
    let ctx = PrepareContext { base_dir: ".".into(), params: yaml.clone() };
    let prepared = (spec.prepare)(&yaml, &ctx).unwrap_or_else(|p| panic!("{p:?}"));
    let bctx = BuildContext {
        node: "m".into(),
        graph_name: "g".into(),
        trial: "t".into(),
        seed: 4,
        run_dir: std::env::temp_dir(),
        duration_limit_us: None,
    };
    (prepared.build)(&bctx).unwrap_or_else(|e| panic!("{e}"))
}

/// Truth of one propeller ramping 6000 -> 8000 RPM over 20 s, at 200 Hz, in 0.1 s messages.
fn ramp() -> Vec<Message> {
    (0..200)
        .map(|m| {
            let estimates: Vec<SpeedEstimate> = (0..20)
                .map(|k| {
                    let t_us = (m * 20 + k) * 5000;
                    SpeedEstimate::without_image(0, t_us, 6000.0 + 2000.0 * t_us as f64 / 20e6, "flight_truth")
                })
                .collect();
            let t_us = estimates.last().map_or(0, |e| e.t_us);
            Message::Speed(Arc::new(SpeedMsg { estimates, t_us }))
        })
        .collect()
}

fn drive(op: &mut dyn Operator, input: Vec<Message>) -> Vec<SpeedEstimate> {
    let mut out = Outputs::new(Arc::new(AtomicBool::new(false)));
    for m in input {
        op.process(0, &m, &mut out).expect("process");
    }
    op.finish(&mut out).expect("finish");
    out.take()
        .into_iter()
        .flat_map(|(_, m)| match m {
            Message::Speed(s) => s.estimates.clone(),
            _ => Vec::new(),
        })
        .collect()
}

#[test]
fn measured_speeds_resample_exactly_without_error() {
    let est = drive(measured("{ rel_error: 0, update_rate_hz: 40 }").as_mut(), ramp());
    // 40 Hz from the first truth sample: one every 25 ms after t = 0 up to 19.995 s.
    assert_eq!(est.len(), 799);
    for e in &est {
        assert_eq!(e.t_us % 25_000, 0);
        let truth = 6000.0 + 2000.0 * e.t_us as f64 / 20e6;
        assert!((e.rpm - truth).abs() < 1e-9, "{} vs {truth}", e.rpm);
        assert_eq!(e.method, "measured");
    }
}

#[test]
fn measured_speeds_carry_the_configured_mean_relative_error() {
    for (params, want) in [("{ rel_error: 0.01, update_rate_hz: 200 }", 0.01), ("{ distance_m: 10, update_rate_hz: 200 }", 0.00236)] {
        let est = drive(measured(params).as_mut(), ramp());
        let rmae = est.iter().map(|e| (e.rpm / (6000.0 + 2000.0 * e.t_us as f64 / 20e6) - 1.0).abs()).sum::<f64>() / est.len() as f64;
        assert!((rmae / want - 1.0).abs() < 0.06, "{params}: RMAE {rmae} vs {want} over {}", est.len());
    }
    // Our measured update rate at 60 m (4 Hz).
    let est = drive(measured("{ distance_m: 60 }").as_mut(), ramp());
    assert_eq!(est.len(), 79);
}

#[test]
fn real_px4_logs_become_flight_tables() {
    let Some(data) = shared_data() else {
        println!("SKIP: no ../shared/data (set EVENTPRO_DATA): real PX4 logs not read");
        return;
    };
    let quad = data.join("flightlogs/px4_fmuv3_quad_escrpm_gps_mission.ulg");
    let out = temp_dir("ulog-quad");
    let o = eventpro(&["flight", "--from-ulog", quad.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o));
    let tables = out.join("flight/default/tables");
    let rotors = read_lines(&tables.join("rotor_speeds.csv"));
    assert_eq!(rotors.len() - 1, 127 * 4, "4 ESCs at ~3 Hz");
    assert!(rotors[1].contains(",esc_rpm,"), "{}", rotors[1]);
    assert_eq!(read_lines(&tables.join("gps.csv")).len() - 1, 179);
    assert_eq!(read_lines(&tables.join("flight_truth.csv")).len() - 1, 315);
    verify_rrd(&out.join("flight/default/logs/flight.rrd"));

    let x500 = data.join("flightlogs/px4_fmuv6xrt_x500_gps_motors.ulg");
    let out = temp_dir("ulog-x500");
    let o = eventpro(&["flight", "--from-ulog", x500.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o));
    let provenance = std::fs::read_to_string(out.join("flight/default/provenance.json")).expect("provenance");
    assert!(provenance.contains("corrupt record skipped at byte 942588"), "{provenance}");
    assert!(provenance.contains("motor_command"), "commands are flagged: {provenance}");
    let rotors = read_lines(&out.join("flight/default/tables/rotor_speeds.csv"));
    assert_eq!(rotors.len() - 1, 953 * 4);
}

/// Mean `rel_error` of the `speed_estimates` rows whose time satisfies `keep`, and how many
/// propellers have such rows.
fn rmae(rows: &[String], keep: impl Fn(i64) -> bool) -> (f64, usize, usize) {
    let header: Vec<&str> = rows[0].split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap_or_else(|| panic!("no column {name}"));
    let (t, e, p) = (col("t_us"), col("rel_error"), col("propeller"));
    let mut errors = Vec::new();
    let mut props = std::collections::BTreeSet::new();
    for r in &rows[1..] {
        let f: Vec<&str> = r.split(',').collect();
        if keep(f[t].parse().expect("t_us")) {
            errors.push(f[e].parse::<f64>().expect("rel_error"));
            props.insert(f[p].to_string());
        }
    }
    (errors.iter().sum::<f64>() / errors.len().max(1) as f64, errors.len(), props.len())
}

#[test]
fn count_every_rotation_tracks_the_rotors_of_a_flight() {
    let out = temp_dir("flight-events");
    let o = eventpro(&["run", "experiments/erc/flight_events.yaml", "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o));
    let rows = read_lines(&out.join("flight_events/default/tables/speed_estimates.csv"));
    let (hover, n_hover, props_hover) = rmae(&rows, |t| t < 1_000_000);
    let (moving, n_moving, props_moving) = rmae(&rows, |t| t >= 1_000_000);
    println!("flight_events: hover RMAE {:.3} % ({n_hover} estimates), moving {:.3} % ({n_moving})", hover * 100.0, moving * 100.0);
    assert_eq!((props_hover, props_moving), (6, 6), "every rotor is tracked in both phases");
    assert!(n_hover > 100 && n_moving > 200);
    assert!(hover < 0.005, "hover RMAE {hover}");
    assert!(moving < 0.02, "moving RMAE {moving}");
    let truth = read_lines(&out.join("flight_events/default/tables/flight_truth.csv"));
    assert!(truth.iter().any(|l| l.contains(",pitch,")), "the flight's own tables: same flight");
}

/// One moment of a flight: vertical speed up (m/s), horizontal speed (m/s), yaw rate (deg/s,
/// counter-clockwise from above), speeds of the CCW and of the CW rotors.
struct RotorSample {
    up: f64,
    horizontal: f64,
    yaw_rate: f64,
    ccw: Vec<f64>,
    cw: Vec<f64>,
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len() as f64
}

impl RotorSample {
    fn speed(&self) -> f64 {
        mean(&[self.ccw.as_slice(), self.cw.as_slice()].concat())
    }

    /// CW minus CCW mean speed, as a fraction of the mean.
    fn split(&self) -> f64 {
        (mean(&self.cw) - mean(&self.ccw)) / self.speed()
    }
}

/// (descent / climb mean speed, climb and descent sample counts, slope of the split per
/// deg/s of yaw rate, mean split).
fn rotor_signatures(samples: &[RotorSample]) -> (f64, usize, usize, f64, f64) {
    let climb: Vec<f64> = samples.iter().filter(|s| s.up > 0.4 && s.horizontal < 0.6).map(RotorSample::speed).collect();
    let descent: Vec<f64> = samples.iter().filter(|s| s.up < -0.4 && s.horizontal < 0.6).map(RotorSample::speed).collect();
    let (x, y): (Vec<f64>, Vec<f64>) = samples.iter().map(|s| (s.yaw_rate, s.split())).unzip();
    let (mx, my) = (mean(&x), mean(&y));
    let cov: f64 = x.iter().zip(&y).map(|(a, b)| (a - mx) * (b - my)).sum();
    let var: f64 = x.iter().map(|a| (a - mx).powi(2)).sum();
    (mean(&descent) / mean(&climb), climb.len(), descent.len(), cov / var, my)
}

/// Yaw (rad, counter-clockwise from above about up) of an ENU/FLU attitude `w, x, y, z`.
fn enu_yaw(q: [f64; 4]) -> f64 {
    let [w, x, y, z] = q;
    (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z))
}

fn yaw_rate_dps(t: &[f64], yaw: &[f64], i: usize) -> f64 {
    let (a, b) = (i.saturating_sub(1), (i + 1).min(t.len() - 1));
    let d = (yaw[b] - yaw[a] + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
    if t[b] > t[a] { (d / (t[b] - t[a])).to_degrees() } else { 0.0 }
}

#[test]
fn real_quadrotor_rotor_signatures_compared_with_the_simulator() {
    let Some(data) = shared_data() else {
        println!("SKIP: no ../shared/data (set EVENTPRO_DATA): real quadrotor not compared");
        return;
    };
    // Real: PX4 quad X, ESC RPM at ~3 Hz; motors 1, 2 turn CCW, 3, 4 CW (PX4's quad X).
    let log = eventpro_flightlog::FlightLog::read(&data.join("flightlogs/px4_fmuv3_quad_escrpm_gps_mission.ulg")).expect("log");
    let t_local: Vec<f64> = log.local.iter().map(|l| l.t_us as f64 * 1e-6).collect();
    let t_att: Vec<f64> = log.attitude.iter().map(|a| a.t_us as f64 * 1e-6).collect();
    // NED yaw turns clockwise from above: ENU yaw rate is its negative.
    let yaw_ned: Vec<f64> = log.attitude.iter().map(|a| enu_yaw(a.q)).collect();
    let mut real = Vec::new();
    for e in log.esc.iter().filter(|e| e.rpm.iter().sum::<f64>() / 4.0 > 1500.0) {
        let t = e.t_us as f64 * 1e-6;
        let i = t_local.partition_point(|&x| x < t).min(t_local.len() - 1);
        let j = t_att.partition_point(|&x| x < t).min(t_att.len() - 1);
        let l = &log.local[i];
        let yaw_rate = -yaw_rate_dps(&t_att, &yaw_ned, j);
        real.push(RotorSample {
            up: -l.ned_velocity[2],
            horizontal: l.ned_velocity[0].hypot(l.ned_velocity[1]),
            yaw_rate,
            ccw: e.rpm[..2].to_vec(),
            cw: e.rpm[2..].to_vec(),
        });
    }
    // Simulated: the Iris-class quad climbing and descending at the real flight's ~0.65 m/s,
    // and yawing at Moderate rates, rows at the real log's ~3 Hz.
    let sim_samples = |params: eventpro_flight::FlightParams| {
        let (sim, out) = eventpro_flight::FlightSim::run(params.check().expect("valid"), 1).expect("flies");
        let a = &sim.vehicle().airframe;
        let (t, yaw): (Vec<f64>, Vec<f64>) = out.truth.iter().map(|r| (r.t_us as f64 * 1e-6, r.state.yaw())).unzip();
        let mut v = Vec::new();
        for (i, r) in out.truth.iter().enumerate().step_by(66).filter(|(_, r)| !r.state.on_ground) {
            let of = |spin: f64| (0..4).filter(|&k| a.rotors[k].yaw_sign == spin).map(|k| eventpro_flight::rpm(r.state.rotor[k])).collect();
            v.push(RotorSample {
                up: r.state.v.z,
                horizontal: r.state.v.xy().norm(),
                yaw_rate: yaw_rate_dps(&t, &yaw, i),
                ccw: of(-1.0),
                cw: of(1.0),
            });
        }
        v
    };
    let base =
        eventpro_flight::FlightParams { airframe: eventpro_flight::AirframeKind::Quad10in, ..eventpro_flight::FlightParams::default() };
    let mut vertical = sim_samples(eventpro_flight::FlightParams {
        mission: eventpro_flight::MissionKind::Vertical,
        altitude_m: 15.0,
        cruise_mps: 0.65,
        wind: eventpro_flight::WindParams { speed_mps: 2.0, ..Default::default() },
        ..base.clone()
    });
    vertical.extend(sim_samples(eventpro_flight::FlightParams {
        motions: vec![eventpro_flight::Motion::Yaw],
        episodes_per_motion: 6,
        ..base
    }));
    let (r_ratio, r_climb, r_descent, r_slope, r_trim) = rotor_signatures(&real);
    let (s_ratio, s_climb, s_descent, s_slope, s_trim) = rotor_signatures(&vertical);
    println!("| | real PX4 quad (fmuv3 log) | simulated quad_10in |");
    println!("|---|---|---|");
    println!(
        "| descent / climb mean rotor speed (~0.65 m/s) | {r_ratio:.4} ({r_climb} climb, {r_descent} descent samples) | {s_ratio:.4} ({s_climb}, {s_descent}) |"
    );
    println!("| CW - CCW split per deg/s of yaw rate | {:+.4} % | {:+.4} % |", r_slope * 100.0, s_slope * 100.0);
    println!("| mean CW - CCW split (trim) | {:+.2} % | {:+.2} % |", r_trim * 100.0, s_trim * 100.0);
    assert!(r_climb >= 5 && r_descent >= 20, "the real flight climbs and descends");
    // Our rotor-spin convention must agree with PX4's: yawing counter-clockwise speeds up
    // the clockwise rotors, in the log as in the simulator.
    assert!(r_slope > 0.0 && s_slope > 0.0, "yaw split signs: real {r_slope}, simulated {s_slope}");
    // At these speeds climbing and descending differ by under 2 % in both.
    assert!((r_ratio - 1.0).abs() < 0.02 && (s_ratio - 1.0).abs() < 0.02, "{r_ratio} {s_ratio}");
}

#[test]
fn classify_infers_commands_from_a_simulated_flight() {
    let out = temp_dir("classify");
    let script = out.join("script.yaml");
    std::fs::write(&script, "episodes_per_motion: 2\nwind: { speed_mps: 1 }\n").expect("script");
    let o = eventpro(&["flight", script.to_str().unwrap(), "--seed", "2", "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o));
    let tables = out.join("flight/default/tables");
    let c = out.join("classified");
    // Cross-validates on this flight's true speeds and labels, 3 folds, with `extra` options.
    let classify = |extra: &[&str], into: &Path| {
        let (speeds, labels) = (tables.join("rotor_speeds.parquet"), tables.join("motions.csv"));
        let mut args = vec!["classify", speeds.to_str().unwrap(), "--labels", labels.to_str().unwrap(), "--folds", "3"];
        args.extend_from_slice(extra);
        args.extend_from_slice(&["--out", into.to_str().unwrap()]);
        eventpro(&args)
    };
    let model_file = out.join("model.json");
    let o = classify(&["--save-model", model_file.to_str().unwrap()], &c);
    let said = text(&o);
    assert!(o.status.success(), "{said}");
    assert!(said.contains("saved to"), "{said}");
    let accuracy: f64 = said
        .split("svm accuracy ")
        .nth(1)
        .and_then(|s| s.split(' ').next())
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("no accuracy in:\n{said}"));
    // Six classes: chance is 16.7 %.
    assert!(accuracy > 40.0, "{said}");
    assert_eq!(
        header(&c.join("tables/command_predictions.csv")),
        "segment,t_us,motion,predicted,fold,classify_us,speed_latency_us,latency_us"
    );
    assert_eq!(read_lines(&c.join("tables/confusion.csv")).len() - 1, 36);
    assert!(std::fs::read_to_string(c.join("provenance.json")).expect("provenance").contains("git_revision"));
    // Steady span (and differential signals): every window lies in its segment's cruise.
    let steady = out.join("steady");
    let o = classify(&["--span", "steady", "--signals", "differential"], &steady);
    assert!(o.status.success(), "{}", text(&o));
    let motions = read_lines(&tables.join("motions.csv"));
    let col = |name: &str| crate::support::column(&motions[0], name);
    let (seg_col, a_col, b_col) = (col("segment"), col("steady_start_us"), col("steady_end_us"));
    let span_of = |segment: &str| {
        let row = motions[1..].iter().map(|l| l.split(',').collect::<Vec<_>>()).find(|f| f[seg_col] == segment).expect("segment");
        (row[a_col].parse::<i64>().expect("start"), row[b_col].parse::<i64>().expect("end"))
    };
    let windows = read_lines(&steady.join("tables/command_predictions.csv"));
    let all_windows = read_lines(&c.join("tables/command_predictions.csv"));
    assert!(windows.len() > 10 && windows.len() < all_windows.len(), "{} steady vs {} windows", windows.len(), all_windows.len());
    for w in &windows[1..] {
        let f: Vec<&str> = w.split(',').collect();
        let (a, b) = span_of(f[0]);
        let t_end: i64 = f[1].parse().expect("t_us");
        assert!(t_end - 100_000 >= a && t_end <= b, "window ending {t_end} outside the steady span {a}..{b}");
    }
    // Body signals mix by the airframe's layout, which the CLI must be told.
    let o =
        classify(&["--span", "steady", "--signals", "body", "--airframe", "delivery_hex", "--statistics", "mean,std"], &out.join("body"));
    assert!(o.status.success(), "{}", text(&o));
    let provenance = std::fs::read_to_string(out.join("body/provenance.json")).expect("provenance");
    assert!(provenance.contains("\"signals\": \"body\"") && provenance.contains("delivery_hex"), "{provenance}");
    // History features with episode folds: every segment's windows in one fold.
    let o = classify(
        &["--span", "steady", "--signals", "body", "--airframe", "delivery_hex", "--history-ms", "2000", "--folds-by", "segment"],
        &out.join("history"),
    );
    assert!(o.status.success(), "{}", text(&o));
    let rows = read_lines(&out.join("history/tables/command_predictions.csv"));
    let mut fold_of: std::collections::BTreeMap<String, std::collections::BTreeSet<String>> = Default::default();
    for r in &rows[1..] {
        let f: Vec<&str> = r.split(',').collect();
        fold_of.entry(f[0].to_string()).or_default().insert(f[4].to_string());
    }
    assert!(fold_of.len() > 6 && fold_of.values().all(|f| f.len() == 1), "segments split over folds: {fold_of:?}");
    let provenance = std::fs::read_to_string(out.join("history/provenance.json")).expect("provenance");
    assert!(provenance.contains("\"history_ms\": [") && provenance.contains("\"folds_by\": \"segment\""), "{provenance}");
    let o = classify(&["--history-ms", "0"], &out.join("history-zero"));
    assert!(!o.status.success() && text(&o).contains("--history-ms: history lags [0.0] ms"), "{}", text(&o));
    let o = classify(&["--folds-by", "episode"], &out.join("folds-by-episode"));
    assert!(!o.status.success() && text(&o).contains("--folds-by `episode`: expected window or segment"), "{}", text(&o));
    let o = classify(&["--signals", "body"], &out.join("body-without-airframe"));
    assert!(!o.status.success() && text(&o).contains("needs --airframe"), "{}", text(&o));
    let o = classify(&["--signals", "body", "--airframe", "quad_10in"], &out.join("body-wrong-airframe"));
    assert!(!o.status.success() && text(&o).contains("4 arms for 6 propellers"), "{}", text(&o));
    // The saved model on another flight: scored with its labels, and without them.
    let other = out.join("other");
    let o = eventpro(&["flight", script.to_str().unwrap(), "--seed", "9", "--out", other.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o));
    let t2 = other.join("flight/default/tables");
    let model = out.join("model.json");
    let speeds = t2.join("rotor_speeds.parquet");
    let o = eventpro(&[
        "classify",
        speeds.to_str().unwrap(),
        "--model-file",
        model.to_str().unwrap(),
        "--labels",
        t2.join("motions.parquet").to_str().unwrap(),
        "--out",
        out.join("p1").to_str().unwrap(),
    ]);
    let said = text(&o);
    assert!(o.status.success() && said.contains("svm accuracy") && said.contains("saved model"), "{said}");
    let o = eventpro(&[
        "classify",
        speeds.to_str().unwrap(),
        "--model-file",
        model.to_str().unwrap(),
        "--out",
        out.join("p2").to_str().unwrap(),
    ]);
    let said = text(&o);
    assert!(o.status.success() && said.contains("predicted: hover"), "{said}");
    assert_eq!(header(&out.join("p2/tables/command_predictions.csv")), "segment,t_us,motion,predicted,latency_us");
    // The same model in a graph: classify.commands with model_file predicts and scores.
    let graph = out.join("predict.yaml");
    std::fs::write(
        &graph,
        "name: predict\nseed: 9\nnodes:\n\
         \x20 - { id: flight, op: sim.flight, params: { episodes_per_motion: 2, wind: { speed_mps: 1 } } }\n\
         \x20 - { id: commands, op: classify.commands, params: { model_file: model.json }, inputs: { speeds: flight.rotor_speeds, motions: flight.motions } }\n\
         \x20 - { id: confusion, op: sink.table, params: { name: confusion }, inputs: { rows: commands.confusion } }\n",
    )
    .expect("graph");
    let o = eventpro(&["run", graph.to_str().unwrap(), "--out", out.join("runs").to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o));
    assert_eq!(read_lines(&out.join("runs/predict/default/tables/confusion.csv")).len() - 1, 36);
    std::fs::write(out.join("bad.json"), "{\"format\": \"something else\"}").expect("bad model");
    let o = eventpro(&[
        "classify",
        speeds.to_str().unwrap(),
        "--model-file",
        out.join("bad.json").to_str().unwrap(),
        "--out",
        out.join("p3").to_str().unwrap(),
    ]);
    assert!(!o.status.success() && text(&o).contains("bad.json: not a saved command model"), "{}", text(&o));
}

#[test]
fn classify_names_the_file_row_and_column_of_bad_input() {
    let dir = temp_dir("classify-bad");
    let speeds = dir.join("speeds.csv");
    let labels = dir.join("labels.csv");
    let run = |speeds_text: &str, labels_text: &str| {
        std::fs::write(&speeds, speeds_text).expect("speeds");
        std::fs::write(&labels, labels_text).expect("labels");
        let o = eventpro(&[
            "classify",
            speeds.to_str().unwrap(),
            "--labels",
            labels.to_str().unwrap(),
            "--out",
            dir.join("o").to_str().unwrap(),
        ]);
        assert!(!o.status.success());
        text(&o)
    };
    let good_speeds: String = std::iter::once("propeller,t_us,rpm".to_string())
        .chain((0..100).map(|i| format!("0,{},6000", i * 5000)))
        .collect::<Vec<_>>()
        .join("\n");
    let said = run(&good_speeds, "t_start_us,t_end_us,motion\n0,400000,hover\n400000,500000,loop\n");
    assert!(said.contains("labels.csv: row 3, column `motion`: `loop`: expected one of hover, yaw, roll, pitch, climb, descent"), "{said}");
    let said = run("propeller,t_us,rpm\n0,5000,6000\n0,1000,6000\n", "t_start_us,t_end_us,motion\n0,400000,hover\n");
    assert!(said.contains("speeds.csv: row 3, column `t_us`: 1000 goes back in time for propeller 0"), "{said}");
    let said = run("propeller,time,rpm\n0,5000,6000\n", "t_start_us,t_end_us,motion\n0,400000,hover\n");
    assert!(said.contains("speeds.csv: no column `t_us`"), "{said}");
    let said = run(&good_speeds, "t_start_us,t_end_us,motion\n0,50000,hover\n");
    assert!(said.contains("no segment is as long as one 0.100 s window"), "{said}");
    let with_span = |span: &str| {
        let (s, l, o) = (speeds.to_str().unwrap(), labels.to_str().unwrap(), dir.join("o"));
        let o = eventpro(&["classify", s, "--labels", l, "--span", span, "--out", o.to_str().unwrap()]);
        assert!(!o.status.success());
        text(&o)
    };
    let said = with_span("steady");
    assert!(said.contains("labels.csv: no column `steady_start_us`"), "{said}");
    let said = with_span("cruise");
    assert!(said.contains("--span `cruise`: expected episode or steady"), "{said}");
}

#[test]
fn the_commands_graph_classifies_measured_and_true_speeds() {
    let out = temp_dir("erc-commands");
    let o = eventpro(&["run", "experiments/erc/quick/commands.yaml", "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o));
    let tables = out.join("erc_commands/default/tables");
    let accuracy = |name: &str| {
        let rows = read_lines(&tables.join(format!("{name}.csv")));
        assert_eq!(rows.len() - 1, 36, "{name}: six by six");
        let (mut right, mut all) = (0u64, 0u64);
        for r in &rows[1..] {
            let f: Vec<&str> = r.split(',').collect();
            let n: u64 = f[3].parse().expect("count");
            all += n;
            if f[1] == f[2] {
                right += n;
            }
        }
        right as f64 / all as f64
    };
    let (measured, truth) = (accuracy("confusion"), accuracy("confusion_true_speeds"));
    println!("erc_commands quick: accuracy {:.1} % on measured speeds, {:.1} % on true speeds", measured * 100.0, truth * 100.0);
    assert!(truth > 0.4 && measured > 0.25, "above chance (16.7 %)");
    assert_eq!(
        header(&tables.join("command_predictions.csv")),
        "trial,segment,t_us,motion,predicted,fold,classify_us,speed_latency_us,latency_us"
    );
    verify_rrd(&out.join("erc_commands/default/logs/commands.rrd"));
    // The saved model predicts another flight from a graph's `model_file`.
    let model = out.join("erc_commands/default/models/commands_svm.json");
    let saved = std::fs::read_to_string(&model).expect("models/commands_svm.json");
    assert!(saved.contains("\"format\":\"eventpro-commands-model/1\""), "{}", &saved[..200.min(saved.len())]);
    let graph = out.join("predict.yaml");
    std::fs::write(
        &graph,
        format!(
            "name: predict\nseed: 2\nnodes:\n  - {{ id: flight, op: sim.flight, params: {{ airframe: delivery_hex, mission: motions, episodes_per_motion: 2 }} }}\n  \
             - {{ id: measured, op: speed.measured, params: {{ distance_m: 20 }}, inputs: {{ speeds: flight.rotor_speeds }} }}\n  \
             - {{ id: svm, op: classify.commands, params: {{ model_file: {} }}, inputs: {{ speeds: measured.estimates, motions: flight.motions }} }}\n  \
             - {{ id: confusion, op: sink.table, params: {{ name: confusion }}, inputs: {{ rows: svm.confusion }} }}\n",
            model.display()
        ),
    )
    .expect("graph");
    let o = eventpro(&["run", graph.to_str().unwrap(), "--out", out.join("predicted").to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o));
    let rows = read_lines(&out.join("predicted/predict/default/tables/confusion.csv"));
    let windows: u64 = rows[1..].iter().map(|r| r.split(',').nth(3).and_then(|n| n.parse::<u64>().ok()).unwrap_or(0)).sum();
    assert!(rows.len() == 37 && windows > 50, "{} rows, {windows} windows", rows.len());
}

#[test]
fn commands_are_classified_on_the_real_quadrotor_log() {
    let Some(data) = shared_data() else {
        println!("SKIP: no ../shared/data (set EVENTPRO_DATA): real-flight command inference not run");
        return;
    };
    let out = temp_dir("ulog-classify");
    let log = data.join("flightlogs/px4_fmuv3_quad_escrpm_gps_mission.ulg");
    let o = eventpro(&["flight", "--from-ulog", log.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o));
    let tables = out.join("flight/default/tables");
    let motions = read_lines(&tables.join("motions.csv"));
    assert!(
        motions.len() > 5 && motions.iter().any(|l| l.ends_with(",yaw")) && motions.iter().any(|l| l.ends_with(",descent")),
        "{motions:?}"
    );
    // ESC RPM at ~3 Hz: 1 s windows hold about three samples per rotor, resampled at 10 Hz.
    let c = out.join("classified");
    let o = eventpro(&[
        "classify",
        tables.join("rotor_speeds.parquet").to_str().unwrap(),
        "--labels",
        tables.join("motions.parquet").to_str().unwrap(),
        "--window-ms",
        "1000",
        "--resample-hz",
        "10",
        "--cutoff-hz",
        "2",
        "--folds",
        "3",
        "--out",
        c.to_str().unwrap(),
    ]);
    let said = text(&o);
    assert!(o.status.success(), "{said}");
    println!("{said}");
    assert!(said.contains("4 propellers, 34 windows of 1000 ms"), "{said}");
    assert!(said.contains("windows per motion: hover 2, yaw 11, roll 0, pitch 4, climb 4, descent 13"), "{said}");
}

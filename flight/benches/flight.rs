//! Flight simulator throughput: simulated seconds per wall second on one core (the
//! localization studies need hundreds of flights; target ≥ 1000x real time for the
//! hexacopter). Prints a table; `cargo bench -p eventpro-flight --bench flight`.

use std::time::Instant;

use eventpro_flight::{AirframeKind, FlightParams, FlightSim, MissionKind, WindParams};

fn main() {
    println!("| airframe | mission | wind m/s | simulated s | wall s (min of 3) | x real time |");
    println!("|---|---|---|---|---|---|");
    for (airframe, mission) in [
        (AirframeKind::DeliveryHex, MissionKind::Spiral),
        (AirframeKind::DeliveryHex, MissionKind::Motions),
        (AirframeKind::Quad10in, MissionKind::Spiral),
        (AirframeKind::Crazyflie2, MissionKind::Vertical),
    ] {
        let params =
            FlightParams { airframe, mission, wind: WindParams { speed_mps: 2.0, ..WindParams::default() }, ..FlightParams::default() };
        let mut best = f64::INFINITY;
        let mut simulated = 0.0;
        for seed in 0..3 {
            let config = params.clone().check().expect("valid bench params");
            let start = Instant::now();
            let (sim, out) = FlightSim::run(config, seed).expect("flies");
            best = best.min(start.elapsed().as_secs_f64());
            simulated = sim.t_s();
            std::hint::black_box(out);
        }
        println!("| {} | {mission:?} | 2 | {simulated:.1} | {best:.3} | {:.0} |", airframe.name(), simulated / best);
    }
}

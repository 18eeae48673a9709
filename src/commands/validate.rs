use std::path::PathBuf;
use std::process::ExitCode;

use eventpro_graph::run::load;

pub fn validate(graphs: &[PathBuf], sets: &[String]) -> anyhow::Result<ExitCode> {
    let sets = super::parse_sets(sets)?;
    let mut bad = 0;
    for g in graphs {
        match load(g, &sets, eventpro_operators::registry()) {
            Ok(e) => println!("ok {}: {} trial(s)", g.display(), e.trials.len()),
            Err(d) => {
                bad += 1;
                eprintln!("{d}");
            }
        }
    }
    Ok(if bad == 0 { ExitCode::SUCCESS } else { ExitCode::from(2) })
}

//! The `eventpro` command line.

mod commands;

// The system allocator, on purpose (docs/decisions.md, session 27). mimalloc (sessions 22-26)
// backed its arena with transparent huge pages; on a VM whose balloon reports free 2 MiB blocks
// back to the host (here: virtio-balloon, `page_reporting_order` 9, after 2 s), every huge page
// a process takes is one the host must fault in again, so a run started more than ~2 s after the
// last spent most of its time in the kernel's page clearing: the 0.2 s quadrotor 0.40 s of wall
// against 0.17 s with glibc's 4 KiB pages. Back to back the two are within about 15 %.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "eventpro",
    version,
    about = "Reproducible event-camera propeller sensing: experiments are YAML graphs of operators.",
    after_help = "Examples:\n  eventpro run experiments/quickstart.yaml\n  eventpro run experiments/quickstart.yaml --set cam.rpm=4500 --out /tmp/runs\n  eventpro validate experiments/*.yaml\n  eventpro ops\n  eventpro inspect recording.raw\n  eventpro sim --scene drone --out drone.raw\n  eventpro view runs/quickstart/default"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run every trial of a graph file and write its run directories.
    #[command(
        after_help = "Examples:\n  eventpro run experiments/quickstart.yaml\n  eventpro run experiments/examples/spinner.yaml --set cam.path=rec.raw --set seed=3\n  eventpro run experiments/ablations/x.yaml --out /tmp/runs"
    )]
    Run {
        graph: PathBuf,
        /// Override a parameter: `node.param=value` (YAML value), `node.op=other.op` (with `node.params={...}` to replace its params), `seed=N` or `repeats=N`.
        #[arg(long = "set", value_name = "PATH=VALUE")]
        sets: Vec<String>,
        /// Root of run directories (default: the graph's `out`, else ./runs).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Run only shard I of N (0-based) of the trials (after cases, sweep and repeats), into <root>/shard-I-of-N/.
        #[arg(long, value_name = "I/N", default_value = "0/1")]
        shard: eventpro_graph::shard::Shard,
        /// No progress bars.
        #[arg(long, short)]
        quiet: bool,
    },
    /// Check graph files; prints every problem, located.
    #[command(after_help = "Example:\n  eventpro validate experiments/*.yaml")]
    Validate {
        #[arg(required = true)]
        graphs: Vec<PathBuf>,
        #[arg(long = "set", value_name = "PATH=VALUE")]
        sets: Vec<String>,
    },
    /// Print a graph as Mermaid (default) or Graphviz DOT.
    #[command(after_help = "Example:\n  eventpro graph experiments/quickstart.yaml --format dot | dot -Tpng > g.png")]
    Graph {
        graph: PathBuf,
        #[arg(long, default_value = "mermaid", value_parser = ["mermaid", "dot"])]
        format: String,
    },
    /// List operators with their ports, params and docs.
    #[command(after_help = "Examples:\n  eventpro ops\n  eventpro ops source.file\n  eventpro ops --json")]
    Ops {
        /// Show only this op.
        op: Option<String>,
        #[arg(long)]
        json: bool,
    },
    /// Write the JSON Schema of graph files (for editor completion).
    #[command(after_help = "Example:\n  eventpro schema --out schema/graph.schema.json")]
    Schema {
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Describe an event file: format, sensor size, duration, event count, rate.
    #[command(after_help = "Example:\n  eventpro inspect ../shared/data/prophesee/spinner_gen3_evt2.raw")]
    Inspect {
        file: PathBuf,
        /// Force the input format (evt2, evt3, dat, aedat4, csv).
        #[arg(long)]
        format: Option<String>,
    },
    /// Convert any readable event file to EVT 3.0 (.raw) or CSV (.csv), chosen by OUT's extension.
    #[command(after_help = "Examples:\n  eventpro convert in.aedat4 out.raw\n  eventpro convert in.raw out.csv")]
    Convert {
        input: PathBuf,
        output: PathBuf,
        /// Force the input format.
        #[arg(long)]
        format: Option<String>,
        /// Sensor size WxH when the input does not say (EVT3 output needs one).
        #[arg(long)]
        sensor: Option<String>,
    },
    /// Simulate propellers into an EVT 3.0 recording plus a ground-truth table.
    #[command(
        after_help = "Examples:\n  eventpro sim --out rec.raw\n  eventpro sim --scene drone --rpm 4000 --duration 0.5 --seed 3 --out drone.raw\n  eventpro sim my_scene.yaml --blades 3 --out rec.raw   # scene file: sim.propeller params\n  eventpro inspect rec.raw"
    )]
    Sim {
        /// A YAML file of `sim.propeller` params; flags override it.
        scene_file: Option<PathBuf>,
        /// indoor_testbed or drone.
        #[arg(long)]
        scene: Option<String>,
        #[arg(long)]
        rpm: Option<f64>,
        #[arg(long)]
        blades: Option<u32>,
        /// Seconds of sensor time.
        #[arg(long)]
        duration: Option<f64>,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// The EVT 3.0 recording to write; the truth goes beside it as <stem>.truth.parquet/.csv.
        #[arg(long)]
        out: PathBuf,
    },
    /// Simulate a multirotor flight (or read a PX4 log) into rotor_speeds, flight_truth, gps and
    /// motions tables plus a 3-D Rerun recording.
    #[command(
        after_help = "Examples:\n  eventpro flight --out /tmp/flight                      # six labelled motions, delivery hexacopter\n  eventpro flight --mission spiral --wind 2 --gps rtk --out /tmp/spiral\n  eventpro flight --airframe crazyflie2 --mission vertical --out /tmp/cf\n  eventpro flight script.yaml --measured-distance 30 --out /tmp/m   # script: sim.flight params\n  eventpro flight --from-ulog log.ulg --out /tmp/real"
    )]
    Flight {
        /// A YAML file of `sim.flight` params; flags override it.
        script: Option<PathBuf>,
        /// delivery_hex (default), quad_10in or crazyflie2.
        #[arg(long)]
        airframe: Option<String>,
        /// motions (default), vertical or spiral.
        #[arg(long)]
        mission: Option<String>,
        /// Seconds of flight (default: the mission's length).
        #[arg(long)]
        duration: Option<f64>,
        /// Mean wind speed at 20 ft, m/s (Dryden turbulence on top).
        #[arg(long)]
        wind: Option<f64>,
        /// consumer (default) or rtk.
        #[arg(long)]
        gps: Option<String>,
        /// Also write `measured_speeds`: the rotor speeds as Count Every Rotation measures them at this distance (m).
        #[arg(long)]
        measured_distance: Option<f64>,
        /// Read a PX4 ULog flight log instead of simulating.
        #[arg(long, conflicts_with_all = ["script", "airframe", "mission", "duration", "wind", "gps"])]
        from_ulog: Option<PathBuf>,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Run directory root (default: runs/flight or runs/flight-<log stem>).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Infer flight commands (the six basic motions) from rotor speeds: window features, a
    /// linfa classifier, stratified k-fold cross-validation (paper section 4.1).
    #[command(
        after_help = "Examples:\n  eventpro flight --out /tmp/f && eventpro classify /tmp/f/flight/default/tables/rotor_speeds.parquet --labels /tmp/f/flight/default/tables/motions.parquet --out /tmp/c\n  eventpro classify speeds.csv --labels motions.csv --model tree --folds 10 --window-ms 500 --out /tmp/c\n\nSpeeds: columns propeller, t_us, rpm (rows sorted by t_us per propeller); labels: t_start_us, t_end_us, motion (hover, yaw, roll, pitch, climb, descent)."
    )]
    Classify {
        /// Speed table (CSV or Parquet): propeller, t_us, rpm.
        speeds: PathBuf,
        /// Label table (CSV or Parquet): t_start_us, t_end_us, motion [, segment]; needed to
        /// train, optional with --model-file (then the predictions are scored).
        #[arg(long, required_unless_present = "model_file")]
        labels: Option<PathBuf>,
        /// Predict with a model saved by --save-model instead of training one.
        #[arg(long)]
        model_file: Option<PathBuf>,
        /// After cross-validation, train on every window and save the model (JSON) here.
        #[arg(long, conflicts_with = "model_file")]
        save_model: Option<PathBuf>,
        /// svm, tree, knn or nb.
        #[arg(long, default_value = "svm")]
        model: String,
        #[arg(long, default_value_t = 5)]
        folds: usize,
        /// Window length T_h, ms.
        #[arg(long, default_value_t = 100.0)]
        window_ms: f64,
        /// Uniform resampling rate of each window, Hz.
        #[arg(long, default_value_t = 300.0)]
        resample_hz: f64,
        /// Causal Butterworth low-pass cutoff, Hz.
        #[arg(long, default_value_t = 50.0)]
        cutoff_hz: f64,
        /// Choose the SVM's C and kernel width per training fold by an inner cross-validation.
        #[arg(long)]
        tune_svm: bool,
        /// What the features describe: rotors (each propeller's squared speed, the paper's),
        /// differential (the collective and each propeller's relative deviation) or body (the
        /// collective and the roll, pitch and yaw torque shares; needs --airframe). See
        /// `classify.commands`' `signals`.
        #[arg(long, default_value = "rotors")]
        signals: String,
        /// The airframe preset whose rotor layout (in its propeller order) body signals mix
        /// by: delivery_hex, quad_10in (PX4 quad X order) or crazyflie2.
        #[arg(long)]
        airframe: Option<String>,
        /// Comma-separated statistics per signal, of mean,std,dominant_hz,energy,entropy
        /// (default all five, the paper's).
        #[arg(long, default_value = "mean,std,dominant_hz,energy,entropy")]
        statistics: String,
        /// Comma-separated lags, ms: append the change of every feature since the window that
        /// ended that long before (see `classify.commands`' `history_ms`; default none).
        #[arg(long, value_delimiter = ',')]
        history_ms: Vec<f64>,
        /// What the folds deal: window (each on its own) or segment (whole labelled segments,
        /// so no episode has windows on both sides).
        #[arg(long, default_value = "window")]
        folds_by: String,
        /// episode (whole labelled segments) or steady (only their cruise: columns
        /// steady_start_us, steady_end_us, as `eventpro flight` writes them).
        #[arg(long, default_value = "episode")]
        span: String,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Output folder (tables/command_predictions, tables/confusion, provenance.json).
        #[arg(long)]
        out: PathBuf,
    },
    /// Fine-tune a trained trajectory model on the start of a real flight (the tables of
    /// `eventpro flight --from-ulog`), leaving the rest of the flight for evaluation.
    #[command(
        after_help = "Example:\n  eventpro flight --from-ulog log.ulg --out /tmp/f\n  eventpro fine-tune-lstm models/quad_10in/lstm.json --tables /tmp/f/flight/default/tables --train-until-s 24 --out models/quad_real\n\nSteps before --train-until-s train (their last quarter validates); score the model from there on, e.g. with metrics.position_error's skip_s."
    )]
    FineTuneLstm {
        /// The model to start from (`lstm.json` of `eventpro train-lstm`).
        model: PathBuf,
        /// Folder with the rotor_speeds, flight_truth, gps and motions tables.
        #[arg(long)]
        tables: PathBuf,
        /// Flight time (s from the first truth row) before which the flight is used.
        #[arg(long)]
        train_until_s: f64,
        /// Refit the speed and displacement statistics on this flight (for another airframe).
        #[arg(long)]
        refit_normalisation: bool,
        #[arg(long, default_value_t = 10)]
        epochs: usize,
        #[arg(long, default_value_t = 1e-3)]
        learning_rate: f64,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Output folder: lstm.json + lstm.safetensors.
        #[arg(long)]
        out: PathBuf,
    },
    /// Train the trajectory model of paper section 4.2 (LSTM encoder-decoder) on simulated
    /// vertical and spiral missions; saves lstm.json + lstm.safetensors for fuse.ekf.
    #[command(
        name = "train-lstm",
        after_help = "Examples:\n  eventpro train-lstm --out models/hex\n  eventpro train-lstm --flights 8 --validation 2 --epochs 5 --out /tmp/m\n  eventpro train-lstm quad.yaml --no-commands --out models/quad   # quad.yaml: sim.flight params, e.g. `airframe: quad_10in`"
    )]
    TrainLstm {
        /// sim.flight params (YAML) every training flight starts from (mission, altitude,
        /// acceleration, wind and seed are drawn per flight).
        script: Option<PathBuf>,
        #[arg(long, default_value_t = 24)]
        flights: usize,
        #[arg(long, default_value_t = 6)]
        validation: usize,
        /// Altitude range, m (MIN:MAX).
        #[arg(long, default_value = "10:50", value_parser = parse_range)]
        altitude: (f64, f64),
        /// Acceleration range, m/s² (MIN:MAX).
        #[arg(long, default_value = "1:4", value_parser = parse_range)]
        accel: (f64, f64),
        /// Mean wind range, m/s (MIN:MAX).
        #[arg(long, default_value = "0:3", value_parser = parse_range)]
        wind: (f64, f64),
        /// Speeds carry Count Every Rotation's measured error and rate at this camera distance,
        /// m (default: each flight's cruise altitude, the camera on the pad).
        #[arg(long)]
        measured_distance: Option<f64>,
        #[arg(long, default_value_t = 20)]
        history: usize,
        #[arg(long, default_value_t = 10)]
        horizon: usize,
        #[arg(long, default_value_t = 64)]
        hidden: usize,
        #[arg(long, default_value_t = 1)]
        layers: usize,
        /// Step rate, Hz.
        #[arg(long, default_value_t = 10.0)]
        rate: f64,
        /// Leave the command one-hot out of the inputs.
        #[arg(long)]
        no_commands: bool,
        #[arg(long, default_value_t = 15)]
        epochs: usize,
        #[arg(long, default_value_t = 64)]
        batch: usize,
        #[arg(long, default_value_t = 2e-3)]
        learning_rate: f64,
        /// White noise on the history's positions during training, m.
        #[arg(long, default_value_t = 0.02)]
        history_noise: f64,
        /// Build the training histories from a constant-velocity filter on the flights' GPS
        /// fixes instead of the true track.
        #[arg(long)]
        filtered_history: bool,
        /// Where the steps' commands come from: `inferred` (as the localization graphs infer
        /// them from the measured speeds: a cross-validated SVM's out-of-fold predictions, each
        /// known at its window's end) or `plan` (the flight plan's segments, exact).
        #[arg(long = "commands", value_enum, default_value_t = commands::train_lstm::CommandSource::Inferred)]
        command_source: commands::train_lstm::CommandSource,
        /// Use every N-th training window.
        #[arg(long, default_value_t = 1)]
        stride: usize,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        #[arg(long)]
        out: PathBuf,
    },
    /// Estimate propeller speeds in any readable recording (built-in Count Every Rotation graph).
    #[command(
        after_help = "Examples:\n  eventpro estimate rec.raw\n  eventpro estimate drone.raw --propellers 6 --blades 2 --rpm-range 1000:9000\n  eventpro estimate unknown_drone.raw --propellers auto\n  eventpro estimate wheel.aedat4 --rpm-range 30:3000 --centre search --min-events 100 --out /tmp/wheel"
    )]
    Estimate {
        file: PathBuf,
        /// Propellers in view (1 to 16), or `auto` to infer them (k-means silhouette, up to 8).
        #[arg(long, default_value = "1")]
        propellers: eventpro_operators::segment::count::PropellerCount,
        #[arg(long, default_value_t = 2)]
        blades: u32,
        /// cmax (ours), evtach or eeppr (the paper's baselines).
        #[arg(long, default_value = "cmax")]
        method: String,
        /// Speeds to search, RPM (MIN:MAX, 0 < MIN < MAX).
        #[arg(long, default_value = "500:12000", value_parser = parse_rpm_range)]
        rpm_range: (f64, f64),
        /// cmax: the least sensor time between two estimates of a propeller, ms (0: every batch). Each tracked estimate costs 0.5-2.1 ms of CPU (p50 of `just realtime`; a rotor's first, with its global scans, 7-34 ms); 2 ms caps a rotor at 500 estimates/s.
        #[arg(long, default_value_t = 2.0)]
        min_interval_ms: f64,
        /// cmax: the axis: `disc` (the segmentation's centre, for symmetric rotors), `fit` (an orbiting marker's; the default with --blades 1) `search` (the hub the first 0.2 s warp sharpest about: a wheel or rotor seen in part; costs seconds once) or `refine` (that hub within 4 px of the segmentation's centre, at the speed found about it: a still rotor the sensor's edge cuts, a close-up).
        #[arg(long, value_parser = ["disc", "fit", "search", "refine"])]
        centre: Option<String>,
        /// cmax: estimate over windows of at least this many turns at the tracked speed, gathering consecutive batches (0: each batch alone). An axis a little off biases a one-blade object's speed over part of a turn, and over whole turns the bias cancels; a two-blade disc a few degrees off frontal, taken as a circle, is biased over part of a blade period (default: 2 with --blades 1, 0.5 (a blade period) with --blades 2 about the disc's centre, else 0).
        #[arg(long, value_parser = min_span_turns)]
        min_span_turns: Option<f64>,
        /// cmax, with --min-span-turns: the longest window, ms (a batch longer than this is estimated alone). Default with --blades 2 about the disc's centre: the batcher's longest batch, 20 (4 with --min-rim-travel-px 0), since a longer window smears a speed that changes; else 250.
        #[arg(long, value_parser = max_span_ms)]
        max_span_ms: Option<f64>,
        /// cmax: batches with fewer events are not estimated (a scene at rest still gives noise events).
        #[arg(long, default_value_t = 0)]
        min_events: u32,
        /// cmax, `--centre disc`: a batch's rim must have travelled this far at the tracked speed before the consistency test may close it, px, after a first batch of 40 bundles that warms the tracked speed up (0: the paper's λ test alone). A simulated hexacopter at 10 / 30 / 50 m: RMAE 0.42 / 3.3 / 5.0 % with 0, 0.03 / 0.06 / 0.05 % with 400, at a fifth to a fortieth of the estimates per second (docs/decisions.md).
        #[arg(long, default_value_t = 400.0)]
        min_rim_travel_px: f64,
        /// cmax, `--centre disc`: the most bundles (500 µs each) a batch takes once its rim travel is reached (the paper's β; 40 while the tracked speed is steady). With 40 throughout, a rotor whose speed ripples by 2 % at 7 Hz was 4.3 % off, 0.12 % with 8 (docs/decisions.md).
        #[arg(long, default_value_t = 8, value_parser = clap::value_parser!(u32).range(1..=1000))]
        max_bundles: u32,
        /// cmax, `--centre disc`: events sampled per batch per pixel of disc radius, when more than the batcher's 1,500 (`sample_events_per_radius_px`); CMax's CPU per estimate grows with it. Randomized scenes of 2-5 blades (`just scene-matrix`, seeds 1-6, 78 rows, scored against the truth's batch mean): 15 without the rate controller left 17 rows above 0.1 % RMAE, all in low light (100 lux); 40 with it at 8 M events/s none (mean 0.055 -> 0.031 %), at about twice the CPU per estimate (docs/decisions.md).
        #[arg(long, default_value_t = 40.0, value_parser = events_per_radius_px)]
        events_per_radius_px: f64,
        /// With a truth table: score each estimate against the truth at its batch's end (`batch_end`: what a reader of the stream has then, half a batch's lag included) or the truth's mean over its batch (`batch_mean`: the estimator's own error under a changing speed). See `metrics.speed_error`.
        #[arg(long, default_value = "batch_end", value_parser = ["batch_end", "batch_mean"])]
        truth_at: String,
        /// The event rate controller, M events/s (0: every event; default 8 with cmax about the disc's centre, else 0: the baselines and an axis of our own read every event): a window whose filtered events exceed that rate passes on about that many, each kept by a hash of its index (`filter.heatmap`'s `max_rate_mev_s`). CMax samples a few thousand events per batch about the disc, so a dense stream's excess costs CPU without informing the estimate; the run's warnings say what was dropped. With 40 events per pixel of radius it costs less CPU than 15 without it on three of the four `just realtime` scenes (the close-up's batcher doubles), at RMAE within 0.01 points or better (docs/decisions.md).
        #[arg(long, value_parser = max_rate_mev_s)]
        max_rate_mev_s: Option<f64>,
        /// Run directory root (default: runs/estimate-<file stem>).
        #[arg(long)]
        out: Option<PathBuf>,
        #[arg(long, default_value_t = 0)]
        seed: u64,
    },
    /// Run every experiment of the paper's evaluation (trials in parallel, unchanged trials
    /// skipped) and write its figures, their data and REPORT.md.
    #[command(
        name = "paper-figures",
        after_help = "Examples:\n  eventpro paper-figures                      # full profile, into reports/out\n  eventpro paper-figures --quick              # few trials, into reports/out-quick\n  eventpro paper-figures --jobs 2 --out /tmp/paper\n  eventpro paper-figures --profile paper --dry-run          # trial counts at the paper's N\n  eventpro paper-figures --profile paper --shard 3/10       # one of ten cluster jobs\n  eventpro report reports/out-paper/shard-*-of-10 --out reports/out-paper"
    )]
    PaperFigures {
        /// Which trials: quick (a smoke test), full (2-3 seeds per point) or paper (the paper's N = 100 per condition).
        #[arg(long, value_enum, default_value = "full")]
        profile: commands::paper::Profile,
        /// Same as `--profile quick`.
        #[arg(long, conflicts_with = "profile")]
        quick: bool,
        /// Where the graph files are.
        #[arg(long, default_value = "experiments/paper")]
        experiments: PathBuf,
        /// Output root: runs/, manifest.json, figures/, data/, REPORT.md (default reports/out, reports/out-quick or reports/out-paper; a shard without --out goes to <that>/shard-I-of-N).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Run only shard I of N (0-based): the trials at positions I, I+N, ... of the whole list. No report: merge the shards with `eventpro report`.
        #[arg(long, value_name = "I/N", default_value = "0/1")]
        shard: eventpro_graph::shard::Shard,
        /// Trials run at once (default: one per core).
        #[arg(long)]
        jobs: Option<usize>,
        /// Train the trajectory models the profile needs, then stop (a cluster's first job, so shards do not train them each).
        #[arg(long)]
        models_only: bool,
        /// List the trials per graph (and in the shard), run nothing.
        #[arg(long)]
        dry_run: bool,
        #[arg(short, long)]
        quiet: bool,
    },
    /// Regenerate the paper's figures and REPORT.md from existing runs (no re-running),
    /// merging several run trees (the shards of a cluster run): a trial found twice under
    /// the same key counts once, expected trials no tree holds are listed as missing.
    #[command(
        after_help = "Examples:\n  eventpro report reports/out --out /tmp/report\n  eventpro report reports/out-paper/shard-*-of-10 --out reports/out-paper\n  eventpro report 'reports/out-paper/shard-*' --out reports/out-paper   # the pattern expanded by eventpro"
    )]
    Report {
        /// Run trees: paper-figures output directories (runs/ and manifest.json inside), or runs/ directories; patterns allowed.
        #[arg(required = true, num_args = 1..)]
        runs: Vec<PathBuf>,
        #[arg(long)]
        out: PathBuf,
    },
    /// Open a run's Rerun recording(s) in the viewer.
    #[command(after_help = "Example:\n  eventpro view runs/quickstart/default")]
    View { run: PathBuf },
}

/// SIGINT/SIGTERM: the first asks running graphs to stop (sources end their streams, sinks
/// write what they have, provenance says `interrupted`); a second one exits at once (130).
fn stop_on_signals() {
    let stop = eventpro_graph::runtime::stop_flag();
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        // The shutdown goes first: it fires only once the flag is already set.
        let registered =
            signal_hook::flag::register_conditional_shutdown(signal, 130, stop).and_then(|_| signal_hook::flag::register(signal, stop));
        if let Err(e) = registered {
            tracing::warn!("cannot handle signal {signal}: {e}; an interrupted run will not flush its sinks");
        }
    }
}

/// glibc's heap parameters for a process that hands packets of 0.1-2 MB between threads.
/// By default glibc grew a thread's heap by what an allocation lacked plus 128 KiB, an
/// `mprotect` each time under the arena's lock (the 0.2 s quadrotor made 1,841; 44 with
/// 16 MiB), mapped blocks from 128 KiB afresh until a free raised that threshold, and trimmed
/// a heap's top from 128 KiB, each page faulted in again at its next use. Any of these set
/// freezes the others, so all three are: blocks up to 32 MiB (glibc's most) come from the
/// heaps, which keep up to 64 MiB free at their top (docs/decisions.md, session 27).
fn tune_heap() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: sets glibc's malloc parameters (plain stores), before any other thread runs.
    unsafe {
        libc::mallopt(libc::M_TOP_PAD, 16 << 20);
        libc::mallopt(libc::M_MMAP_THRESHOLD, 32 << 20);
        libc::mallopt(libc::M_TRIM_THRESHOLD, 64 << 20);
    }
}

fn main() -> ExitCode {
    tune_heap();
    tracing_subscriber::fmt().with_env_filter(tracing_subscriber::EnvFilter::from_default_env()).with_writer(std::io::stderr).init();
    stop_on_signals();
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Run { graph, sets, out, shard, quiet } => commands::run::run(&graph, &sets, out.as_deref(), shard, quiet),
        Command::Validate { graphs, sets } => commands::validate::validate(&graphs, &sets),
        Command::Graph { graph, format } => commands::graph::graph(&graph, &format),
        Command::Ops { op, json } => commands::ops::ops(op.as_deref(), json),
        Command::Schema { out } => commands::ops::schema(out.as_deref()),
        Command::Inspect { file, format } => commands::files::inspect(&file, format.as_deref()),
        Command::Convert { input, output, format, sensor } => {
            commands::files::convert(&input, &output, format.as_deref(), sensor.as_deref())
        }
        Command::View { run } => commands::view::view(&run),
        Command::PaperFigures { profile, quick, experiments, out, shard, jobs, models_only, dry_run, quiet } => {
            commands::paper::paper_figures(&commands::paper::PaperArgs {
                experiments: &experiments,
                profile: if quick { commands::paper::Profile::Quick } else { profile },
                shard,
                out: out.as_deref(),
                jobs,
                quiet,
                models_only,
                dry_run,
            })
        }
        Command::Report { runs, out } => commands::paper::report(&runs, &out),
        Command::Estimate {
            file,
            propellers,
            blades,
            method,
            rpm_range,
            min_interval_ms,
            centre,
            min_span_turns,
            max_span_ms,
            min_events,
            min_rim_travel_px,
            max_bundles,
            events_per_radius_px,
            truth_at,
            max_rate_mev_s,
            out,
            seed,
        } => commands::estimate::estimate(&commands::estimate::EstimateArgs {
            file: &file,
            propellers,
            blades,
            method: &method,
            rpm_range,
            min_interval_ms,
            centre: centre.as_deref(),
            min_span_turns,
            max_span_ms,
            min_events,
            min_rim_travel_px,
            max_bundles,
            events_per_radius_px,
            truth_at: &truth_at,
            max_rate_mev_s,
            out: out.as_deref(),
            seed,
        }),
        Command::Classify {
            speeds,
            labels,
            model_file,
            save_model,
            model,
            folds,
            window_ms,
            resample_hz,
            cutoff_hz,
            tune_svm,
            signals,
            airframe,
            statistics,
            history_ms,
            folds_by,
            span,
            seed,
            out,
        } => commands::classify::classify(&commands::classify::ClassifyArgs {
            speeds: &speeds,
            labels: labels.as_deref(),
            model_file: model_file.as_deref(),
            save_model: save_model.as_deref(),
            model: &model,
            folds,
            window_ms,
            resample_hz,
            cutoff_hz,
            tune_svm,
            signals: &signals,
            airframe: airframe.as_deref(),
            statistics: &statistics,
            history_ms: &history_ms,
            folds_by: &folds_by,
            span: &span,
            seed,
            out: &out,
        }),
        Command::Flight { script, airframe, mission, duration, wind, gps, measured_distance, from_ulog, seed, out } => {
            let out = out.unwrap_or_else(|| commands::flight::default_out(from_ulog.as_deref()));
            commands::flight::flight(&commands::flight::FlightArgs {
                script: script.as_deref(),
                airframe: airframe.as_deref(),
                mission: mission.as_deref(),
                duration,
                wind,
                gps: gps.as_deref(),
                measured_distance,
                from_ulog: from_ulog.as_deref(),
                seed,
                out: &out,
            })
        }
        Command::FineTuneLstm { model, tables, train_until_s, refit_normalisation, epochs, learning_rate, seed, out } => {
            commands::fine_tune::fine_tune_lstm(&commands::fine_tune::FineTuneArgs {
                model: &model,
                tables: &tables,
                train_until_s,
                refit_normalisation,
                train: eventpro_localize::TrainParams {
                    epochs,
                    learning_rate,
                    seed,
                    batch: 32,
                    ..eventpro_localize::TrainParams::default()
                },
                out: &out,
            })
        }
        Command::TrainLstm {
            script,
            flights,
            validation,
            altitude,
            accel,
            wind,
            measured_distance,
            history,
            horizon,
            hidden,
            layers,
            rate,
            no_commands,
            epochs,
            batch,
            learning_rate,
            history_noise,
            filtered_history,
            command_source,
            stride,
            seed,
            out,
        } => commands::train_lstm::train_lstm(&commands::train_lstm::TrainArgs {
            script: script.as_deref(),
            flights,
            validation,
            altitude,
            accel,
            wind,
            measured_distance,
            config: eventpro_localize::ModelConfig {
                history,
                horizon,
                hidden,
                layers,
                rate_hz: rate,
                rotors: 0,
                use_commands: !no_commands,
            },
            train: eventpro_localize::TrainParams {
                epochs,
                batch,
                learning_rate,
                history_noise_m: history_noise,
                stride,
                seed,
                ..eventpro_localize::TrainParams::default()
            },
            seed,
            filtered_history,
            commands: command_source,
            out: &out,
            code_key: None,
            quiet: false,
        }),
        Command::Sim { scene_file, scene, rpm, blades, duration, seed, out } => {
            commands::sim::sim(scene_file.as_deref(), &commands::sim::SimOverrides { scene, rpm, blades, duration, seed }, &out)
        }
    };
    match result {
        Ok(code) => code,
        Err(e) => match e.downcast_ref::<commands::InvalidGraph>() {
            Some(invalid) => {
                eprintln!("{invalid}");
                ExitCode::from(2)
            }
            None => {
                eprintln!("error: {e:#}");
                ExitCode::FAILURE
            }
        },
    }
}

/// `MIN:MAX` with `0 < MIN < MAX`.
fn parse_rpm_range(s: &str) -> Result<(f64, f64), String> {
    let (a, b) = parse_range(s)?;
    if !(a > 0.0 && b > a) {
        return Err(format!("`{s}`: expected MIN:MAX with 0 < MIN < MAX, e.g. 500:12000"));
    }
    Ok((a, b))
}

/// `MIN:MAX` (or one value) as a range.
fn parse_range(s: &str) -> Result<(f64, f64), String> {
    let (a, b) = s.split_once(':').unwrap_or((s, s));
    let (a, b) = (a.trim().parse::<f64>().map_err(|e| format!("`{s}`: {e}"))?, b.trim().parse::<f64>().map_err(|e| format!("`{s}`: {e}"))?);
    if !(a.is_finite() && b.is_finite() && a <= b) {
        return Err(format!("`{s}`: expected MIN:MAX with MIN <= MAX"));
    }
    Ok((a, b))
}

/// Events per pixel of radius: the batcher's `sample_events_per_radius_px` range.
fn events_per_radius_px(s: &str) -> Result<f64, String> {
    number_within(s, 0.0..=1e4, "a number from 0 to 10000")
}

fn min_span_turns(s: &str) -> Result<f64, String> {
    number_within(s, 0.0..=100.0, "turns from 0 (each batch alone) to 100")
}

fn max_span_ms(s: &str) -> Result<f64, String> {
    number_within(s, 1.0..=10_000.0, "ms from 1 to 10000")
}

fn max_rate_mev_s(s: &str) -> Result<f64, String> {
    number_within(s, 0.0..=1e5, "M events/s from 0 (every event) to 100000")
}

/// A flag's number, refused outside `range` with what was `expected`.
fn number_within(s: &str, range: std::ops::RangeInclusive<f64>, expected: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(v) if range.contains(&v) => Ok(v),
        _ => Err(format!("`{s}`: expected {expected}")),
    }
}

# eventpro recipes. `just --list` shows them.

export CARGO_TARGET_DIR := env_var_or_default("CARGO_TARGET_DIR", env_var("HOME") + "/.cache/eventpro-target")

# Run all tests (installs the Rerun CLI so .rrd files get `rerun rrd verify`-ed).
test:
    python3 -m pip install --quiet --disable-pip-version-check rerun-sdk==0.36.3 || echo "rerun-sdk not installed: .rrd verification will be skipped"
    cargo test --workspace
    deploy/check.sh

# The main job: Count Every Rotation on a simulated propeller; prints speeds against truth,
# what the run wrote and its directory (dev profile, shared with the tests).
quickstart:
    cargo run -- run experiments/quickstart.yaml

# Benchmarks, release build (decode, simulator, CMax, baselines, the CER pipeline end to end).
bench:
    cargo bench -p eventpro-events --bench decode
    cargo bench -p eventpro-sim --bench generate
    cargo bench -p eventpro-cer --bench cmax
    cargo bench -p eventpro-cer --bench baselines
    cargo bench -p eventpro-cer --bench segment
    cargo bench -p eventpro-cer --bench sample
    cargo bench -p eventpro-flight --bench flight
    cargo bench -p eventpro-erc --bench commands
    cargo bench -p eventpro-localize --bench step
    cargo bench --bench pipeline

# Count Every Rotation on randomized simulated scenes, as a user runs it (RMAE with and
# without first estimates), e.g. `just scene-matrix 24 3`.
scene-matrix ROWS="16" SEED="1":
    cargo build --release --bin eventpro
    benches/scene_matrix.sh {{ROWS}} {{SEED}}

# Prints events/s, wall, real-time factor, CPU per node, CMax p50/p99 per estimate and RMAE.
# Each run starts 3 s after the last, as a user's does (REALTIME_PAUSE_S=0: back to back;
# docs/decisions.md, session 27).
# Real time of eventpro estimate, whole process: four 0.2 s scenes and a 1 s hexacopter (median of RUNS runs)
realtime RUNS="5":
    cargo build --release --bin eventpro
    benches/realtime.py {{RUNS}}

# The paper's evaluation, every experiments/paper/*.yaml then figures and REPORT.md
# (`just paper-figures` full into reports/out; `just paper-figures quick` into reports/out-quick).
paper-figures PROFILE="full":
    cargo run --release -- paper-figures {{ if PROFILE == "quick" { "--quick" } else { "" } }}

# Train the trajectory model the localization graphs read (models/delivery_hex; release).
models:
    cargo run --release -- train-lstm --out models/delivery_hex

# Figures and REPORT.md again from existing runs, e.g. `just report reports/out`.
report OUT="reports/out":
    cargo run --release -- report {{OUT}}/runs --out {{OUT}}

# Submit the paper's evaluation to Slurm in SHARDS array tasks, then the merged report.
slurm-paper-figures SHARDS="20":
    cargo build --release --bin eventpro
    deploy/slurm/submit.sh {{SHARDS}}

# Lint the Slurm scripts and Kubernetes manifests (also part of `just test`).
check-deploy:
    deploy/check.sh

# fmt + clippy, warnings are errors.
lint:
    cargo fmt --all -- --check
    cargo clippy --workspace --all-targets -- -D warnings

# Regenerate the committed JSON Schema of graph files.
schema:
    cargo run -- schema --out schema/graph.schema.json

# Open a run's Rerun recordings, e.g. `just view runs/quickstart/default`.
view RUN:
    cargo run -- view {{RUN}}

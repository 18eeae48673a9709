# eventpro recipes. `just --list` shows them.

export CARGO_TARGET_DIR := env_var_or_default("CARGO_TARGET_DIR", env_var("HOME") + "/.cache/eventpro-target")

# Run all tests (installs the Rerun CLI so .rrd files get `rerun rrd verify`-ed).
test:
    python3 -m pip install --quiet --disable-pip-version-check rerun-sdk==0.36.3 || echo "rerun-sdk not installed: .rrd verification will be skipped"
    cargo test --workspace

# The main job: run the quickstart graph and print its run directory (dev profile: it shares
# the test build, and the compute crates are optimised in it anyway).
quickstart:
    cargo run -- run experiments/quickstart.yaml

# Benchmarks (release build): EVT3 decode throughput, simulator generation speed, CMax latency,
# the Count Every Rotation pipeline end to end.
bench:
    cargo bench -p eventpro-events --bench decode
    cargo bench -p eventpro-sim --bench generate
    cargo bench -p eventpro-cer --bench cmax
    cargo bench --bench pipeline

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

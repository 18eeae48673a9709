#!/usr/bin/env python3
"""Real time on this machine (issue 17): `eventpro estimate` as a whole process (start-up,
decoding, tables and .rrd included) on four 0.2 s simulated scenes and the hexacopter over
1 s, median wall time of RUNS runs.
Prints one table: scene, events/s of the scene, wall, real-time factor (sensor time / wall),
the process's CPU (user + system, median), CPU per node, the front end's rate (the scene's
events over the CPU of decode, filter and segmentation: M events/s per core), the sink's
share of the process's CPU (its node with Rerun's threads), the share no node accounts for
(start-up, the main thread), CMax CPU per estimate (p50 / p99) and RMAE. Usage (`just realtime`):
  benches/realtime.py [RUNS]        EVENTPRO names the binary (default: the release build)
With EVENTPRO_BASELINE naming a second binary, each of its runs follows one of EVENTPRO's
(A B A B ...) and a second table gives, per scene, the medians of the pairs' ratios A/B of
wall and CPU time: on a machine whose speed drifts (a shared VM), a ratio of runs taken in
turn stays meaningful where two tables taken minutes apart do not.
Each run starts REALTIME_PAUSE_S seconds (default 3) after the last one ended, as a user's
run starts after a pause: on a VM whose balloon hands free 2 MiB blocks back to the host
(free page reporting, 2 s after they were freed), a run started right after another reuses
the memory the host still backs and is up to 2-3x faster than a first run
(docs/decisions.md, session 27). REALTIME_PAUSE_S=0 times runs back to back.
"""
import csv
import resource
import os
import statistics
import subprocess
import sys
import tempfile
import time

RUNS = int(sys.argv[1]) if len(sys.argv) > 1 else 5
BIN = os.environ.get("EVENTPRO") or os.path.join(
    os.environ.get("CARGO_TARGET_DIR", os.path.expanduser("~/.cache/eventpro-target")), "release", "eventpro")
DURATION_S = 0.2
BASELINE = os.environ.get("EVENTPRO_BASELINE")
# Flags added to every `eventpro estimate` (e.g. ESTIMATE_ARGS="--events-per-radius-px 15").
EXTRA = os.environ.get("ESTIMATE_ARGS", "").split()
PAUSE_S = float(os.environ.get("REALTIME_PAUSE_S", "3"))
HEXACOPTER = "scene: drone\ndistance_m: 10\nrpm: 4000\n"
# name, sim.propeller params, propellers to estimate, sensor time (s). Issue 17's four
# scenes last 0.2 s, so start-up and each rotor's warm-up (the batcher's two global scans)
# weigh in them; the last row is the hexacopter over 1 s, nearer a recording's steady state.
SCENES = [
    ("indoor rotor, 1 m", "scene: indoor_testbed\nrpm: 6000\n", 1, DURATION_S),
    ("quadrotor, 5 m", "scene: drone\npropellers: 4\ndistance_m: 5\nrpm: 4000\n", 4, DURATION_S),
    ("hexacopter, 10 m", HEXACOPTER, 6, DURATION_S),
    ("close-up, 0.2 m, 6000 RPM", "scene: indoor_testbed\ndistance_m: 0.2\nrpm: 6000\n", 1, DURATION_S),
    ("hexacopter, 10 m, 1 s", HEXACOPTER, 6, 1.0),
]


def read_csv(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def quantile(values, q):
    v = sorted(values)
    return v[round((len(v) - 1) * q)] if v else float("nan")


def timed(binary, args):
    """Wall and CPU (user + system) seconds of one run of `binary args`, and its result."""
    time.sleep(PAUSE_S)
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    started = time.perf_counter()
    done = subprocess.run([binary] + args, capture_output=True, text=True)
    wall = time.perf_counter() - started
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime, done


def main():
    work = tempfile.mkdtemp(prefix="eventpro-realtime-")
    rows = []
    ratios = []
    for i, (name, scene, propellers, duration_s) in enumerate(SCENES):
        scene_file = os.path.join(work, f"s{i}.yaml")
        with open(scene_file, "w") as f:
            f.write(scene + f"duration_s: {duration_s}\n")
        rec = os.path.join(work, f"r{i}.raw")
        subprocess.run([BIN, "sim", scene_file, "--seed", "1", "--out", rec], check=True, capture_output=True)
        walls, cpus, sink_shares, outside_shares = [], [], [], []
        pair_walls, pair_cpus = [], []
        for _ in range(RUNS):
            out = os.path.join(work, f"o{i}")
            args = ["estimate", rec, "--propellers", str(propellers), "--out", out] + EXTRA
            wall, cpu, done = timed(BIN, args)
            walls.append(wall)
            cpus.append(cpu)
            if done.returncode != 0:
                sys.exit(f"{name}: eventpro estimate failed:\n{done.stdout}{done.stderr}")
            if BASELINE:
                base_args = ["estimate", rec, "--propellers", str(propellers), "--out", os.path.join(work, f"b{i}")] + EXTRA
                base_wall, base_cpu, base = timed(BASELINE, base_args)
                if base.returncode != 0:
                    sys.exit(f"{name}: the baseline's eventpro estimate failed:\n{base.stdout}{base.stderr}")
                pair_walls.append(wall / base_wall)
                pair_cpus.append(cpu / base_cpu)
            # Shares of this run's own CPU. The sink's node counts Rerun's threads
            # (`helper_cpu`); what no node accounts for is start-up and the main thread.
            tables = os.path.join(out, "estimate", "default", "tables")
            metrics = {m["node"]: m for m in read_csv(os.path.join(tables, "metrics.csv"))}
            node_ms = {n: float(m["cpu_ms"]) for n, m in metrics.items() if m["cpu_ms"]}
            run_ms = 1e3 * cpus[-1]
            sink_shares.append(100 * node_ms.get("viz", 0.0) / run_ms)
            outside_shares.append(100 * (run_ms - sum(node_ms.values())) / run_ms)
        estimates = read_csv(os.path.join(tables, "speed_estimates.csv"))
        events = int(metrics["cam"]["items_out"])
        errors = [float(e["rel_error"]) for e in estimates if e["rel_error"]]
        compute = [float(e["compute_us"]) / 1e3 for e in estimates if e["compute_us"]]
        wall = statistics.median(walls)
        cpu = ", ".join(f"{n} {float(m['cpu_ms']):.0f}" for n, m in metrics.items() if m["cpu_ms"] and float(m["cpu_ms"]) >= 1)
        front_ms = sum(node_ms.get(n, 0.0) for n in ("cam", "filter", "seg"))
        process_ms = 1e3 * statistics.median(cpus)
        if BASELINE:
            ratios.append((name, statistics.median(pair_walls), min(pair_walls), max(pair_walls), statistics.median(pair_cpus)))
        rows.append((name, events / duration_s / 1e6, wall, duration_s / wall, process_ms, cpu, events / front_ms / 1e3,
                     statistics.median(sink_shares), statistics.median(outside_shares), quantile(compute, 0.5),
                     quantile(compute, 0.99), len(compute), 100 * sum(errors) / len(errors) if errors else float("nan")))
    print(f"eventpro estimate, whole process, median of {RUNS} runs, {DURATION_S} s of each scene but the last ({BIN}), "
          f"each run {PAUSE_S:g} s after the last")
    print("| scene | M events/s | wall s | real-time factor | process CPU ms | CPU ms per node | front end M events/s/core "
          "| sink (viz, Rerun's threads) % CPU | start-up and main thread % CPU | CMax ms per estimate p50 / p99 | estimates | RMAE % |")
    print("|---|---:|---:|---:|---:|---|---:|---:|---:|---:|---:|---:|")
    for r in rows:
        print(f"| {r[0]} | {r[1]:.1f} | {r[2]:.3f} | {r[3]:.2f}x | {r[4]:.0f} | {r[5]} | {r[6]:.1f} | {r[7]:.1f} | {r[8]:.0f} "
              f"| {r[9]:.2f} / {r[10]:.2f} | {r[11]} | {r[12]:.3f} |")
    if BASELINE:
        print(f"\nA = {BIN}, B = {BASELINE}, run in turn: medians of the {RUNS} pairs' ratios")
        print("| scene | wall A/B | wall A/B min-max | CPU A/B |")
        print("|---|---:|---:|---:|")
        for name, wall, lo, hi, cpu in ratios:
            print(f"| {name} | {wall:.3f} | {lo:.2f}-{hi:.2f} | {cpu:.3f} |")


if __name__ == "__main__":
    main()

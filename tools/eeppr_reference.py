#!/usr/bin/env python3
"""Runs the EEPPR reference implementation (Kolář et al. 2024, github.com/JackPieCZ/EEPPR,
GPL-3.0: fetched by the user, never copied here) on an event CSV, for the port-vs-reference
fixture `tests/fixtures/eeppr_reference.json`.

The reference reads RAW files through Prophesee's Metavision SDK, which is not freely
installable. This script stands in for the four Metavision names it uses (RawReader,
EventsIterator, RoiFilterAlgorithm, BaseFrameGenerationAlgorithm) with readers of a
`t,x,y,p` CSV (`eventpro convert REC out.csv`), then calls the reference's own `EEPPR.run()`
once: one read of `--read-t` microseconds from the first event, as its single-segment mode
does. Our stand-ins start the file's time at its first event (the reference shifts every
read to start at zero, and skips the empty intervals a RAW file begins with).

Needs: numpy, scipy, sparse, einops, torch (CPU), tqdm, matplotlib.

  python3 tools/eeppr_reference.py --eeppr /path/to/EEPPR --csv rec.csv --size 640 480 \\
      --roi 200 80 430 330 --read-t 50000
prints one JSON object: the reference's frequency (Hz) and its per-window frequencies.
"""
import argparse
import json
import sys
import types

import numpy as np

EVENT_DTYPE = np.dtype([("x", "<u2"), ("y", "<u2"), ("p", "<i2"), ("t", "<i8")])


def read_csv(path):
    data = np.loadtxt(path, delimiter=",", skiprows=1, dtype=np.int64, ndmin=2)
    events = np.zeros(len(data), dtype=EVENT_DTYPE)
    events["t"], events["x"], events["y"], events["p"] = data[:, 0], data[:, 1], data[:, 2], data[:, 3]
    events["t"] -= events["t"].min()
    return events


def install_metavision_stand_ins(events, width, height):
    """Modules `metavision_core.event_io` and `metavision_sdk_core` over `events`."""

    class RawReader:
        def __init__(self, path, max_events=None):
            self.width, self.height = width, height
            self.position = 0

        def get_size(self):
            return self.height, self.width

        def reset(self):
            self.position = 0

        def load_delta_t(self, delta_t):
            begin = self.position
            end = begin + delta_t
            self.position = end
            return events[(events["t"] >= begin) & (events["t"] < end)].copy()

    def events_iterator(path, delta_t, max_duration):
        for begin in range(0, max_duration, delta_t):
            yield events[(events["t"] >= begin) & (events["t"] < begin + delta_t)]

    class Buffer:
        def __init__(self):
            self.events = np.zeros(0, dtype=EVENT_DTYPE)

        def numpy(self):
            return self.events

    class RoiFilterAlgorithm:
        def __init__(self, x0, y0, x1, y1, output_relative_coordinates=False):
            self.bounds = (x0, y0, x1, y1)

        def get_empty_output_buffer(self):
            return Buffer()

        def process_events(self, ev, out):
            x0, y0, x1, y1 = self.bounds
            keep = (ev["x"] >= x0) & (ev["x"] <= x1) & (ev["y"] >= y0) & (ev["y"] <= y1)
            out.events = ev[keep]

    class BaseFrameGenerationAlgorithm:
        @staticmethod
        def generate_frame(ev, image):
            pass

    core = types.ModuleType("metavision_core")
    event_io = types.ModuleType("metavision_core.event_io")
    event_io.RawReader = RawReader
    event_io.EventsIterator = events_iterator
    core.event_io = event_io
    sdk = types.ModuleType("metavision_sdk_core")
    sdk.RoiFilterAlgorithm = RoiFilterAlgorithm
    sdk.BaseFrameGenerationAlgorithm = BaseFrameGenerationAlgorithm
    sys.modules.update({"metavision_core": core, "metavision_core.event_io": event_io, "metavision_sdk_core": sdk})
    return RawReader


def main():
    a = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    a.add_argument("--eeppr", required=True, help="a checkout of github.com/JackPieCZ/EEPPR")
    a.add_argument("--csv", required=True)
    a.add_argument("--size", type=int, nargs=2, required=True, metavar=("WIDTH", "HEIGHT"))
    a.add_argument("--roi", type=int, nargs=4, required=True, metavar=("X0", "Y0", "X1", "Y1"))
    a.add_argument("--read-t", type=int, required=True)
    a.add_argument("--aggreg-t", type=int, default=100)
    args = a.parse_args()
    events = read_csv(args.csv)
    raw_reader = install_metavision_stand_ins(events, *args.size)
    sys.path.insert(0, f"{args.eeppr}/method")
    from eeppr import EEPPR  # the reference's own code

    x0, y0, x1, y1 = args.roi
    ns = argparse.Namespace(
        file=args.csv, output_dir="/tmp", aggreg_t=args.aggreg_t, read_t=args.read_t, win_size=45, event_count=1800,
        roi_coords={"x0": x0, "y0": y0, "x1": x1, "y1": y1}, aggreg_fn="median", decimals=6, viz_corr_resp=False,
        device="cpu", log="WARNING", verbose=False,
    )
    result, windows, _ = EEPPR(ns, "/tmp", raw_reader(args.csv)).run()
    print(json.dumps({
        "frequency_hz": None if result is None or np.isnan(result) else float(result),
        "window_frequencies_hz": None if windows is None else [float(f) for f in np.ravel(windows)],
    }))


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""An event stream of a rotating propeller, made independently of `eventpro sim` (numpy
only, no code shared with the simulator): a check of Count Every Rotation on events we did
not make with our own renderer (issue 14).

Model: N blades, each a dark wedge of constant chord over a bright background, on a disc
of radius R px centred at (cx, cy), seen at a view angle (the disc's minor axis shrinks by
its cosine) with its major axis at `--major-deg`. Every sensor pixel whose back-projection
lies on the disc between the hub and the rim fires once per blade edge that crosses it: OFF
as a blade's leading edge darkens it, ON as its trailing edge passes, each time jittered
(`--jitter-us`). The speed may ripple (`--ripple-rpm` at `--ripple-hz`); crossing times are
found by inverting the tabulated blade angle. Uniform background noise at `--noise-hz` per
pixel. Writes `OUT.csv` (t,x,y,p; µs, p 1 = ON) and `OUT.truth.csv` (the columns
`eventpro sim` writes) so that `eventpro estimate OUT.csv` scores itself.

Usage: tools/blade_events.py OUT [--blades 2] [--radius-px 160] [--view-deg 5] [--rpm 5000] ...
"""
import argparse

import numpy as np


def main():
    a = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    a.add_argument("out")
    # Each option's type is its default's.
    defaults = {"blades": 2, "radius-px": 160.0, "hub-px": 12.0, "chord-px": 18.0, "view-deg": 5.0,
                "major-deg": 20.0, "rpm": 5000.0, "ripple-rpm": 0.0, "ripple-hz": 5.0,
                "duration-s": 0.3, "jitter-us": 15.0, "noise-hz": 2.0, "seed": 1}
    for name, default in defaults.items():
        a.add_argument("--" + name, type=type(default), default=default)
    o = a.parse_args()
    if o.rpm <= 0 or not 0 <= o.ripple_rpm < o.rpm or (o.ripple_rpm and o.ripple_hz <= 0):
        a.error("expected --rpm > 0, 0 <= --ripple-rpm < --rpm and, with a ripple, --ripple-hz > 0")
    if not 0 <= o.view_deg < 90 or not 0 < o.hub_px < o.radius_px:
        a.error("expected 0 <= --view-deg < 90 and 0 < --hub-px < --radius-px")
    rng = np.random.default_rng(o.seed)
    size = int(2 * o.radius_px + 40)
    cx = cy = size / 2.0
    k = np.cos(np.radians(o.view_deg))
    phi = np.radians(o.major_deg)
    duration_us = o.duration_s * 1e6

    # The blade angle over time, tabulated at 1 µs: omega(t) = w0 + ripple sin(2 pi f t).
    t_table = np.arange(0.0, duration_us + 1.0)
    w0 = o.rpm * 2 * np.pi / 60e6
    wr = o.ripple_rpm * 2 * np.pi / 60e6
    fr = 2 * np.pi * o.ripple_hz / 1e6
    theta0 = 0.3
    theta = theta0 + w0 * t_table + (wr / fr) * (1 - np.cos(fr * t_table)) if o.ripple_rpm else theta0 + w0 * t_table

    # Every pixel's place on the disc (pixel centres at integer coordinates, as eventpro's):
    # rotate by -phi, stretch the minor axis back by 1/k.
    ys, xs = np.mgrid[0:size, 0:size]
    dx, dy = xs - cx, ys - cy
    u = dx * np.cos(phi) + dy * np.sin(phi)
    v = (-dx * np.sin(phi) + dy * np.cos(phi)) / k
    r = np.hypot(u, v)
    on_disc = (r >= o.hub_px) & (r <= o.radius_px)
    px, py, pr, pa = xs[on_disc], ys[on_disc], r[on_disc], np.arctan2(v[on_disc], u[on_disc])
    half_width = 0.5 * o.chord_px / pr

    events = []
    last_turn = int(np.ceil(theta[-1] / (2 * np.pi))) + 1
    for blade in range(o.blades):
        for sign, polarity in ((-1.0, 0), (1.0, 1)):
            # The edge reaches the pixel when the blade's angle is the pixel's, less (leading
            # edge) or plus (trailing) half the blade's angular width, modulo whole turns.
            edge = pa + sign * half_width - 2 * np.pi * blade / o.blades
            for turn in range(-1, last_turn + 1):
                target = edge + 2 * np.pi * turn
                hit = (target >= theta[0]) & (target <= theta[-1])
                t = np.interp(target[hit], theta, t_table) + rng.normal(0.0, o.jitter_us, hit.sum())
                events.append(np.column_stack([t, px[hit], py[hit], np.full(hit.sum(), polarity)]))
    n_noise = rng.poisson(o.noise_hz * o.duration_s * size * size)
    events.append(
        np.column_stack(
            [rng.uniform(0, duration_us, n_noise), rng.integers(0, size, n_noise), rng.integers(0, size, n_noise), rng.integers(0, 2, n_noise)]
        )
    )
    ev = np.concatenate(events)
    ev = ev[(ev[:, 0] >= 0) & (ev[:, 0] < duration_us)]
    ev = ev[np.argsort(ev[:, 0], kind="stable")].astype(np.int64)
    with open(o.out + ".csv", "w") as f:
        f.write("t,x,y,p\n")
        np.savetxt(f, ev, fmt="%d", delimiter=",")

    with open(o.out + ".truth.csv", "w") as f:
        f.write("propeller,t_us,rpm,phase_rad,cx,cy,radius_px,radius_minor_px,blades,direction\n")
        for t_us in range(0, int(duration_us) + 1, 1000):
            rpm = o.rpm + o.ripple_rpm * np.sin(fr * t_us)
            # Blade 0's angle in the image: its direction on the disc, foreshortened, turned
            # by the major axis's angle.
            phase = (phi + np.arctan2(k * np.sin(theta[t_us]), np.cos(theta[t_us]))) % (2 * np.pi)
            f.write(f"0,{t_us},{rpm},{phase},{cx},{cy},{o.radius_px},{o.radius_px * k},{o.blades},1\n")
    print(f"{len(ev)} events, {size}x{size} px, disc {o.radius_px} px at {o.view_deg} deg, {o.rpm} RPM")


if __name__ == "__main__":
    main()

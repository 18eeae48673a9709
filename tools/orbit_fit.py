#!/usr/bin/env python3
"""An independent measure of a one-marker recording's speed (issue 14): tracks the marker (the
densest cluster of events) in short time slices and fits its centroids with a circular orbit
at constant angular speed, centre, radius, phase and speed jointly (Gauss-Newton), and again
with a constant angular acceleration. It shares no code with Count Every Rotation: no warping,
no contrast, no segmentation. Needs numpy only.

  eventpro convert ../shared/data/prophesee/spinner_gen3_evt2.raw /tmp/spinner.csv
  python3 tools/orbit_fit.py /tmp/spinner.csv [--slice-us 250 500 1000] [--half-box-px 18]

Prints one line per slice length: centroids, the fitted orbit, the speed in rev/s with its
standard error, and the residual (px).
"""
import argparse

import numpy as np


def read_events(path):
    data = np.loadtxt(path, delimiter=",", skiprows=1, dtype=np.int64)
    return data[:, 0], data[:, 1].astype(float), data[:, 2].astype(float)


def marker_track(t, x, y, slice_us, half_box, cell=5):
    """Centroid of the densest cell's neighbourhood, refined three times, per time slice."""
    width, height = int(x.max()) + 1, int(y.max()) + 1
    bins = [int(np.ceil(width / cell)), int(np.ceil(height / cell))]
    track = []
    for t0 in range(int(t.min()), int(t.max()) - slice_us + 1, slice_us):
        inside = (t >= t0) & (t < t0 + slice_us)
        if inside.sum() == 0:
            continue
        h, _, _ = np.histogram2d(x[inside], y[inside], bins=bins, range=[[0, bins[0] * cell], [0, bins[1] * cell]])
        k = int(np.argmax(h))
        cx, cy = (k // bins[1] + 0.5) * cell, (k % bins[1] + 0.5) * cell
        for _ in range(3):
            near = inside & (np.abs(x - cx) < half_box) & (np.abs(y - cy) < half_box)
            if not near.any():
                break
            cx, cy = x[near].mean(), y[near].mean()
        else:
            track.append((t[near].mean() * 1e-6, cx, cy))
    return np.array(track)


def gauss_newton(residual, q, iterations=60):
    q = np.array(q, float)
    for _ in range(iterations):
        r = residual(q)
        jac = np.empty((len(r), len(q)))
        for j in range(len(q)):
            dq = np.zeros(len(q))
            dq[j] = 1e-6 * max(1.0, abs(q[j]))
            jac[:, j] = (residual(q + dq) - r) / dq[j]
        step = np.linalg.lstsq(jac, -r, rcond=None)[0]
        q = q + step
        if np.abs(step).max() < 1e-10:
            break
    r = residual(q)
    covariance = np.linalg.inv(jac.T @ jac) * (r @ r) / (len(r) - len(q))
    return q, r, covariance


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("csv", help="t,x,y,p events (`eventpro convert REC out.csv`)")
    ap.add_argument("--slice-us", type=int, nargs="+", default=[250, 500, 1000])
    ap.add_argument("--half-box-px", type=float, default=18.0, help="half side of the box the marker's centroid is taken in")
    a = ap.parse_args()
    t, x, y = read_events(a.csv)
    for slice_us in a.slice_us:
        track = marker_track(t, x, y, slice_us, a.half_box_px)
        if len(track) < 6:
            raise SystemExit(f"slice {slice_us} us: {len(track)} centroids, too few to fit an orbit (a larger --half-box-px?)")
        ts, xs, ys = track[:, 0], track[:, 1], track[:, 2]
        tc = ts - ts.mean()
        # Start: an algebraic circle fit (Kasa), then the unwrapped angle's slope.
        c = np.linalg.lstsq(np.c_[2 * xs, 2 * ys, np.ones_like(xs)], xs**2 + ys**2, rcond=None)[0]
        cx, cy = c[0], c[1]
        radius = np.sqrt(c[2] + cx**2 + cy**2)
        omega, phase = np.polyfit(tc, np.unwrap(np.arctan2(ys - cy, xs - cx)), 1)

        def orbit(q, accel=0.0):
            angle = q[3] + q[4] * tc + 0.5 * accel * tc**2
            return np.r_[xs - q[0] - q[2] * np.cos(angle), ys - q[1] - q[2] * np.sin(angle)]

        q, r, cov = gauss_newton(orbit, [cx, cy, radius, phase, omega])
        qa, ra, cova = gauss_newton(lambda q: orbit(q, q[5]), np.r_[q, 0.0])
        rev = lambda w: abs(w) / (2 * np.pi)
        print(
            f"slice {slice_us} us, {len(ts)} centroids: centre ({q[0]:.2f}, {q[1]:.2f}) px, radius {q[2]:.2f} px, "
            f"{rev(q[4]):.4f} ± {np.sqrt(cov[4, 4]) / (2 * np.pi):.4f} rev/s, residual {np.sqrt(np.mean(r**2)):.2f} px; "
            f"with acceleration: {rev(qa[4]):.4f} ± {np.sqrt(cova[4, 4]) / (2 * np.pi):.4f} rev/s at mid-clip, "
            f"{qa[5] / (2 * np.pi) * np.sign(qa[4]):.1f} ± {np.sqrt(cova[5, 5]) / (2 * np.pi):.1f} rev/s²"
        )


if __name__ == "__main__":
    main()

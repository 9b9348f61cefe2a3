#!/usr/bin/python3
"""Whether a strip's front has reached its steady state, judged from a result file.

  bench/steady_front.py RESULT.h5 [--window 1.0] [--speed-tol 0.01] [--layer-tol 0.05]

Two criteria, on the last two windows of colony time (default one hour each), both fixed before
any run was judged by them (docs/BENCHMARKS.md, strip2d W = 2000 um):
  - the front speed, the least-squares slope of front_position against time in each window,
    differs between the two by less than speed-tol (relative);
  - the active layer's width (observable active_layer_width), averaged over each window,
    differs by less than layer-tol (relative).
Prints both windows' figures and the verdict; exit 0 if steady, 1 if not, 2 for a file without
the series. Only python3 and python3-h5py.
"""
import argparse
import sys

import h5py


def series(f, name):
    g = f["observables"][name]
    return list(g["time"][:]), list(g["value"][:])


def slope(ts, xs):
    n = len(ts)
    mt, mx = sum(ts) / n, sum(xs) / n
    stt = sum((t - mt) ** 2 for t in ts)
    return sum((t - mt) * (x - mx) for t, x in zip(ts, xs)) / stt


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("result")
    ap.add_argument("--window", type=float, default=1.0, help="colony hours per window")
    ap.add_argument("--speed-tol", type=float, default=0.01)
    ap.add_argument("--layer-tol", type=float, default=0.05)
    a = ap.parse_args()
    try:
        with h5py.File(a.result, "r") as f:
            tf, xf = series(f, "front_position")
            tl, wl = series(f, "active_layer_width")
    except (OSError, KeyError) as e:
        print(f"{a.result}: no front_position / active_layer_width series ({e})", file=sys.stderr)
        return 2
    end = tf[-1]
    windows = [(end - 2 * a.window, end - a.window), (end - a.window, end)]
    if windows[0][0] < tf[0]:
        print(f"{a.result}: the run is {end - tf[0]:.2f} h long, shorter than two windows", file=sys.stderr)
        return 1
    speeds, layers = [], []
    for lo, hi in windows:
        k = [i for i, t in enumerate(tf) if lo <= t <= hi]
        m = [i for i, t in enumerate(tl) if lo <= t <= hi]
        if len(k) < 3 or not m:
            print(f"{a.result}: too few samples in [{lo:.2f}, {hi:.2f}] h", file=sys.stderr)
            return 1
        speeds.append(slope([tf[i] for i in k], [xf[i] for i in k]))
        layers.append(sum(wl[i] for i in m) / len(m))
        print(f"[{lo:.3f}, {hi:.3f}] h: front speed {speeds[-1]:.2f} um/h ({len(k)} samples), "
              f"active layer {layers[-1]:.2f} um ({len(m)} samples)")
    ds = abs(speeds[1] - speeds[0]) / abs(speeds[1])
    dl = abs(layers[1] - layers[0]) / abs(layers[1])
    ok = ds < a.speed_tol and dl < a.layer_tol
    print(f"speed change {100 * ds:.2f}% (< {100 * a.speed_tol:g}%), active layer change {100 * dl:.2f}% "
          f"(< {100 * a.layer_tol:g}%): {'steady' if ok else 'not steady'}; front moved {xf[-1] - xf[0]:.1f} um "
          f"in {end - tf[0]:.3f} h")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())

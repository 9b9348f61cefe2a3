#!/usr/bin/python3
"""One growth run, measured as it grows: the cost of a colony-hour against the number of
mobile cells, and the resident memory against the total number of cells, from the first
cell to the last (radial2d passes through every size on its way to 1e7).

  bench/scaling_run.py run COLONY SPEC.json OUTDIR [--threads 2]
      runs `COLONY run SPEC -o OUTDIR/run.h5 --report OUTDIR/report.jsonl --threads N --quiet`,
      sampling the process's VmRSS (/proc/PID/status) every 0.5 s into OUTDIR/rss.csv;
      then writes OUTDIR/scaling.csv (below) and prints a summary line. --resume: the run
      resumes from its checkpoint (stopped by SIGTERM, say), the report and samples go on.
  bench/scaling_run.py tabulate OUTDIR
      writes OUTDIR/scaling.csv again from its report.jsonl and rss.csv.
  bench/scaling_run.py chart OUTDIR [OUTDIR2 ...] --out FIGURE.svg [--label A --label B]
      the two charts side by side (log-log), one curve per run folder.

scaling.csv, one row per stretch of 20 progress reports (about 20 s of wall time; 4 below 2e5
cells, fewer in a short run):
  wall_s, sim_h, cells, frozen, mobile, cell_steps, wall_per_colony_hour_s,
  seconds_per_mobile_cell_hour, rss_mib (the largest VmRSS sampled in the stretch)
frozen comes from the metrics samples (every output.metrics_interval), interpolated in
colony time; mobile = cells - frozen. Only python3 and (for the chart) python3-matplotlib.
"""
import bisect
import csv
import json
import os
import subprocess
import sys
import time


def rss_kb(pid):
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1])
    except OSError:
        return None
    return None


def run(colony, spec, outdir, threads, resume=False):
    os.makedirs(outdir, exist_ok=True)
    report = os.path.join(outdir, "report.jsonl")
    rss_path = os.path.join(outdir, "rss.csv")
    offset = 0.0
    if resume:  # the run's own resume: its report goes on, and the memory samples after the last
        with open(rss_path) as f:
            last = f.read().strip().splitlines()[-1]
        offset = float(last.split(",")[0]) if not last.startswith("wall") else 0.0
    elif os.path.exists(report):
        os.remove(report)
    cmd = [colony, "run", spec, "-o", os.path.join(outdir, "run.h5"), "--report", report,
           "--threads", str(threads), "--quiet"] + ([] if resume else ["--fresh"])
    t0 = time.time() - offset
    p = subprocess.Popen(cmd)
    with open(rss_path, "a" if resume else "w") as f:
        if not resume:
            f.write("wall_s,rss_kb\n")
        while p.poll() is None:
            r = rss_kb(p.pid)
            if r is not None:
                f.write(f"{time.time() - t0:.2f},{r}\n")
                f.flush()
            time.sleep(0.5)
    wall = time.time() - t0
    tabulate(outdir)
    print(json.dumps({"exit": p.returncode, "wall_s": round(wall, 1), "command": " ".join(cmd)}))
    return p.returncode


def tabulate(outdir):
    progress, samples = [], []
    with open(os.path.join(outdir, "report.jsonl")) as f:
        for line in f:
            if not line.endswith("\n"):
                continue
            e = json.loads(line)
            if e.get("event") == "progress":
                progress.append(e["progress"])
            elif e.get("event") == "metrics":
                samples.append(e["sample"])
    rss = []
    with open(os.path.join(outdir, "rss.csv")) as f:
        for row in csv.DictReader(f):
            rss.append((float(row["wall_s"]), int(row["rss_kb"])))
    st = [s["time"] for s in samples]
    sf = [s["frozen_cells"] for s in samples]

    def frozen_at(t):
        if not st:
            return 0
        k = bisect.bisect_left(st, t)
        if k <= 0:
            return sf[0]
        if k >= len(st):
            return sf[-1]
        a = (t - st[k - 1]) / (st[k] - st[k - 1]) if st[k] > st[k - 1] else 0
        return sf[k - 1] + a * (sf[k] - sf[k - 1])

    rows = []
    # 20 reports (~20 s) a row in long runs, 4 while the colony is small (it grows 10x in the
    # first 20 s); fewer in a short run.
    stride = max(1, min(20, len(progress) // 10))
    k0, k = 0, min(stride, 4)
    while k < len(progress):
        a, b = progress[k0], progress[k]
        k0, k = k, k + (min(stride, 4) if b["cells"] < 2e5 else stride)
        dt = b["time"] - a["time"]
        dw = b["wall_seconds"] - a["wall_seconds"]
        if dt <= 0 or dw <= 0:
            continue
        t_mid = 0.5 * (a["time"] + b["time"])
        cells = 0.5 * (a["cells"] + b["cells"])
        frozen = frozen_at(t_mid)
        mobile = max(cells - frozen, 1.0)
        in_stretch = [r for w, r in rss if a["wall_seconds"] <= w <= b["wall_seconds"]]
        rows.append({"wall_s": round(b["wall_seconds"], 2), "sim_h": round(t_mid, 5), "cells": round(cells),
                     "frozen": round(frozen), "mobile": round(mobile),
                     "cell_steps": b["cell_steps"] - a["cell_steps"],
                     "wall_per_colony_hour_s": round(dw / dt, 3),
                     "seconds_per_mobile_cell_hour": dw / dt / mobile,
                     "rss_mib": round(max(in_stretch) / 1024, 1) if in_stretch else ""})
    with open(os.path.join(outdir, "scaling.csv"), "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0].keys()) if rows else ["wall_s"])
        w.writeheader()
        w.writerows(rows)
    return rows


def chart(dirs, out, labels):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4.4))
    for i, d in enumerate(dirs):
        with open(os.path.join(d, "scaling.csv")) as f:
            rows = list(csv.DictReader(f))
        lab = labels[i] if i < len(labels) else os.path.basename(d.rstrip("/"))
        ax1.loglog([float(r["mobile"]) for r in rows], [float(r["wall_per_colony_hour_s"]) for r in rows], ".-", ms=3, label=lab)
        mem = [r for r in rows if r["rss_mib"]]
        ax2.loglog([float(r["cells"]) for r in mem], [float(r["rss_mib"]) for r in mem], ".-", ms=3, label=lab)
    # Guides of slope 1 through the last run's last point: cost in proportion to the mobile
    # cells, memory in proportion to every cell.
    if rows:
        xm, ym = float(rows[-1]["mobile"]), float(rows[-1]["wall_per_colony_hour_s"])
        ax1.loglog([xm / 30, xm * 3], [ym / 30, ym * 3], "k--", lw=0.8, alpha=0.5, label="slope 1")
        if mem:
            xc, yc = float(mem[-1]["cells"]), float(mem[-1]["rss_mib"])
            ax2.loglog([xc / 300, xc * 3], [yc / 300, yc * 3], "k--", lw=0.8, alpha=0.5, label="slope 1")
    ax1.set_xlabel("mobile cells")
    ax1.set_ylabel("wall seconds per colony-hour (2 threads)")
    ax1.set_title("cost of a colony-hour")
    ax2.set_xlabel("cells (total)")
    ax2.set_ylabel("resident memory, MiB")
    ax2.set_title("memory")
    for ax in (ax1, ax2):
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out)


def main(argv):
    if len(argv) >= 4 and argv[0] == "run":
        threads = 2
        if "--threads" in argv:
            threads = int(argv[argv.index("--threads") + 1])
        return run(argv[1], argv[2], argv[3], threads, "--resume" in argv)
    if len(argv) >= 2 and argv[0] == "tabulate":
        tabulate(argv[1])
        return 0
    if len(argv) >= 3 and argv[0] == "chart" and "--out" in argv:
        out = argv[argv.index("--out") + 1]
        labels = [argv[k + 1] for k, a in enumerate(argv) if a == "--label"]
        skip = {out} | set(labels)
        dirs = [a for a in argv[1:] if not a.startswith("--") and a not in skip]
        chart(dirs, out, labels)
        return 0
    print(__doc__, file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

#!/usr/bin/python3
"""The Python client (python/colony) against a real colonyd on 127.0.0.1 (a free port), started
and stopped here: submit, wait, events, observables, pictures, download, numpy arrays, plots,
errors; then the P3 example end to end. Exits 1 on the first failure.

    test_client.py COLONYD WORKDIR
"""
import os
import shutil
import signal
import subprocess
import sys
import time

here = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(here, "..", "..", "python"))
import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from colony import Client, ColonyError, Result

colonyd, work = sys.argv[1], sys.argv[2]
shutil.rmtree(work, ignore_errors=True)
os.makedirs(work)
port_file = os.path.join(work, "port")
daemon = subprocess.Popen([colonyd, "--port", "0", "--port-file", port_file, "--data-dir", os.path.join(work, "data"),
                           "--workers", "2", "--threads-per-job", "1"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
failures = []


def check(cond, what):
    if not cond:
        failures.append(what)
        print("FAIL:", what)


try:
    for _ in range(100):
        if os.path.exists(port_file) and open(port_file).read().strip():
            break
        time.sleep(0.1)
    url = "http://127.0.0.1:" + open(port_file).read().strip()
    c = Client(url)
    check("strip2d" in c.processes(), "processes lists strip2d")

    # A bad spec: the error names the field, before anything runs.
    try:
        c.submit({"scene": "strip2d", "params": {"width": -3}})
        check(False, "a negative width was accepted")
    except ColonyError as e:
        check(e.status == 400 and "params.width" in str(e), "bad spec error: %s" % e)

    job = c.submit({"scene": "strip2d", "seed": 2, "params": {"width": 30}, "stop": {"time": 0.4},
                    "output": {"metrics_interval": 0.01, "snapshot_interval": 0.05, "author": "Test Client"}})
    kinds = {}
    for kind, data in job.events():
        kinds[kind] = kinds.get(kind, 0) + 1
    check(kinds.get("metrics", 0) > 10 and kinds.get("status", 0) >= 1, "events: %s" % kinds)
    final = job.wait(progress=True)
    check(final["status"] == "successful", "final status %s" % final["status"])

    obs = job.observables()
    path = os.path.join(work, "strip.h5")
    r = job.result(path)
    check(os.path.exists(os.path.join(work, "strip.xmf")), "the XDMF sidecar came with the result")
    check("strip.h5:/particles/cells/position/value" in open(os.path.join(work, "strip.xmf")).read(),
          "the sidecar points at the downloaded file")
    t, front = r.observable("front_position")
    check(np.array_equal(t, obs["time"]) and np.array_equal(front, obs["front_position"]),
          "the file's front equals the service's observables")
    cells = r.cells(-1)
    check(len(cells["x"]) == final["metrics"]["cells"], "last frame has %d cells, metrics %d" % (len(cells["x"]), final["metrics"]["cells"]))
    check(np.all((cells["x"] >= 0) & (cells["x"] < 30)), "x wrapped into the strip")
    check(np.allclose(cells["x_unwrapped"] % 30, cells["x"]), "unwrapped x = x + image * W")
    check(len(set(cells["lineage"])) <= len(r.cells(0)["x"]), "lineages are founders of the first frame")
    check(r.f["h5md/author"].attrs["name"] in (b"Test Client", "Test Client"), "the author is the one the spec named")
    field, xs, ys = r.nutrient(-1)
    check(field.shape == (len(ys), len(xs)) and np.all(np.isfinite(field)), "nutrient field %s" % (field.shape,))
    v, err = r.speed(0.2)
    check(v > 0 and err < v, "speed %g +- %g" % (v, err))
    png = job.frame_png(-1, color="lineage", width=400)
    check(png[:8] == b"\x89PNG\r\n\x1a\n", "frame picture is a PNG")
    try:
        job.frame_png(9999)
        check(False, "frame 9999 was served")
    except ColonyError as e:
        check(e.status == 404, "no such frame: %s" % e)
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4))
    r.plot_front(a1)
    r.plot_snapshot(-1, a2)
    fig.savefig(os.path.join(work, "plots.png"))
    check(os.path.getsize(os.path.join(work, "plots.png")) > 10000, "the plots were drawn")

    # The worked example: P3 in a few lines.
    out = os.path.join(work, "p3.png")
    p = subprocess.run([sys.executable, os.path.join(here, "..", "..", "python", "examples", "p3_speed_vs_E.py"), url, out],
                       capture_output=True, text=True)
    check(p.returncode == 0, "the P3 example failed: %s" % p.stderr[-2000:])
    if p.returncode == 0:
        exponent = float(p.stdout.split()[1].rstrip(";"))
        check(abs(exponent - 0.5) < 0.05, "P3 exponent %.3f, the paper's 1/2" % exponent)
        check(os.path.getsize(out) > 10000, "the P3 plot")
        print(p.stdout.strip())
finally:
    daemon.send_signal(signal.SIGTERM)
    daemon.wait(timeout=60)

if failures:
    print("%d failures" % len(failures))
    sys.exit(1)
print("python client: every check passed")

#!/usr/bin/python3
"""The paper's P3 (Fig. 3A): the 1D front speed grows as sqrt(E). Three runs through colonyd,
the speed fitted over the second half of each, a log-log plot with the fitted exponent.

    python/examples/p3_speed_vs_E.py [URL] [OUT.png]        (default http://127.0.0.1:8080)
"""
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from colony import Client

url = sys.argv[1] if len(sys.argv) > 1 else "http://127.0.0.1:8080"
out = sys.argv[2] if len(sys.argv) > 2 else "p3_speed_vs_E.png"
c = Client(url)
Es = [1e6, 4e6, 1.6e7]
jobs = [c.submit({"scene": "agents1d", "params": {"E": E, "beta": 0.7}, "numerics": {"domain_length": 2500},
                  "stop": {"time": 2.5}, "output": {"metrics_interval": 0.02}}) for E in Es]
speeds = []
for j in jobs:
    j.wait(progress=False)
    speeds.append(j.result(os.path.join(os.path.dirname(out) or ".", j.id + ".h5")).speed(1.25))  # over [T/2, T]
v, err = np.array([s[0] for s in speeds]), np.array([s[1] for s in speeds])
b, a = np.polyfit(np.log(Es), np.log(v), 1)
plt.errorbar(Es, v, yerr=err, fmt="o", label="agents1d")
plt.plot(Es, np.exp(a) * np.array(Es) ** b, "--", label="fit: v ~ E^%.3f" % b)
plt.xscale("log"); plt.yscale("log"); plt.xlabel("E (Pa)"); plt.ylabel("v (um/h)"); plt.legend()
plt.title("P3: front speed against E (the paper: exponent 1/2)")
plt.savefig(out, dpi=100)
print("exponent %.3f; speeds %s um/h -> %s" % (b, np.round(v, 2), out))

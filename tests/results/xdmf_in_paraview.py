"""The XDMF sidecar, read by ParaView's XDMF reader (pvbatch), holds the numbers h5py reads.

Run by ctest as: pvbatch xdmf_in_paraview.py COLONY EXAMPLES WORKDIR
For a short run of strip2d, radial2d, vertical2d, agents1d and continuum1d-compressible (colony
run writes OUT.h5 and OUT.xmf), ParaView's "XDMF Reader" opens OUT.xmf and, at every time step,
the cells it shows (count, x, y, every point array) and the nutrient grid (origin, spacing,
values) must equal what h5py reads from the datasets the sidecar names. Exits 1 on the first
difference, naming it.

(ParaView 5.11's Xdmf3 readers crash on HyperSlab data items, ParaView issue 17525; the sidecar
is written for, and tested with, the XDMF Reader that ParaView offers first for .xmf.)
"""
import json
import os
import subprocess
import sys

import h5py
import numpy as np
from paraview import servermanager as sm
from paraview.simple import XDMFReader
from vtkmodules.util.numpy_support import vtk_to_numpy

colony, examples, work = sys.argv[1], sys.argv[2], sys.argv[3]
os.makedirs(work, exist_ok=True)
failures = []


def check(cond, what):
    if not cond:
        failures.append(what)
        print("FAIL:", what)


def run(scene, patch):
    spec = json.load(open(os.path.join(examples, scene + ".json")))
    for k, v in patch.items():
        spec.setdefault(k, {}).update(v)
    path = os.path.join(work, scene + ".json")
    json.dump(spec, open(path, "w"))
    out = os.path.join(work, scene + ".h5")
    subprocess.run([colony, "run", path, "-o", out, "--quiet", "--threads", "1"], check=True)
    return out


def blocks(d):
    if d.IsA("vtkMultiBlockDataSet"):
        out = []
        for b in range(d.GetNumberOfBlocks()):
            out += blocks(d.GetBlock(b))
        return out
    return [d]


cases = {
    "strip2d": {"stop": {"time": 0.15}},
    "radial2d": {"stop": {"cells": 400}},
    "vertical2d": {"stop": {"time": 1.0, "cells": 300}},
    "agents1d": {"stop": {"time": 0.5}},
    "continuum1d-compressible": {"stop": {"time": 0.5}},
}
for scene, patch in cases.items():
    h5 = run(scene, patch)
    xmf = h5[:-3] + ".xmf"
    check(os.path.exists(xmf), scene + ": colony run wrote no " + xmf)
    r = XDMFReader(FileNames=[os.path.abspath(xmf)])
    times = list(r.TimestepValues)
    f = h5py.File(h5, "r")
    cells = "particles/cells" in f
    ref_times = f["particles/cells/length/time"][:] if cells else f["fields/c/time"][:]
    check(np.array_equal(np.array(times), ref_times), scene + ": time steps %s != %s" % (times[:4], ref_times[:4]))
    for k, t in enumerate(times):
        r.UpdatePipeline(time=t)
        bs = blocks(sm.Fetch(r))
        grids = [b for b in bs if b.IsA("vtkUnstructuredGrid")]
        images = [b for b in bs if b.IsA("vtkImageData")]
        if cells:
            check(len(grids) == 1, "%s frame %d: %d point sets" % (scene, k, len(grids)))
            g = grids[0]
            ids = f["particles/cells/id/value"][k]
            n = int(np.sum(ids >= 0))
            check(g.GetNumberOfPoints() == n, "%s frame %d: %d points, h5py %d cells" % (scene, k, g.GetNumberOfPoints(), n))
            pts = vtk_to_numpy(g.GetPoints().GetData())
            pos = f["particles/cells/position/value"][k, :n]
            check(np.array_equal(pts[:, 0], pos[:, 0]), "%s frame %d: x differs" % (scene, k))
            if pos.shape[1] == 2:
                check(np.array_equal(pts[:, 1], pos[:, 1]), "%s frame %d: y differs" % (scene, k))
                o = vtk_to_numpy(g.GetPointData().GetArray("orientation"))
                ori = f["particles/cells/orientation/value"][k, :n]
                check(np.array_equal(o[:, :2], ori) and not o[:, 2].any(), "%s frame %d: orientation differs" % (scene, k))
            for name in ("length", "id", "lineage", "frozen", "nutrient", "growth_rate"):
                a = g.GetPointData().GetArray(name)
                check(a is not None, "%s frame %d: no %s array" % (scene, k, name))
                if a is not None:
                    ref = f["particles/cells/%s/value" % name][k, :n]
                    check(np.array_equal(vtk_to_numpy(a), ref), "%s frame %d: %s differs" % (scene, k, name))
        if "fields/nutrient/value" in f:
            check(len(images) == 1, "%s frame %d: %d grids" % (scene, k, len(images)))
            im = images[0]
            ny, nx = f["fields/nutrient/shape/value"][k]
            x0, y0 = f["fields/nutrient/origin/value"][k]
            h = f["fields/nutrient/spacing"][()]
            check(tuple(im.GetDimensions()) == (nx, ny, 1), "%s frame %d: grid %s, h5py %d x %d" % (scene, k, im.GetDimensions(), nx, ny))
            check(np.allclose(im.GetOrigin()[:2], (x0 + h / 2, y0 + h / 2), rtol=0, atol=1e-9 * h), "%s frame %d: origin" % (scene, k))
            check(np.allclose(im.GetSpacing()[:2], (h, h), rtol=1e-14), "%s frame %d: spacing" % (scene, k))
            c = vtk_to_numpy(im.GetPointData().GetArray("c")).reshape(ny, nx)
            check(np.array_equal(c, f["fields/nutrient/value"][k, :ny, :nx]), "%s frame %d: nutrient differs" % (scene, k))
        if "fields/c/value" in f:
            im = images[-1]
            for name in ("c", "rho", "v", "p"):
                if "fields/%s/value" % name in f:
                    a = im.GetPointData().GetArray(name)
                    check(a is not None and np.array_equal(vtk_to_numpy(a), f["fields/%s/value" % name][k]),
                          "%s frame %d: 1D field %s differs" % (scene, k, name))
    print("%s: %d time steps compared" % (scene, len(times)))
    f.close()

if failures:
    print("%d differences" % len(failures))
    sys.exit(1)
print("ParaView's XDMF reader reads what h5py reads, in every scene")

"""A result file (colony_format 2, strict H5MD 1.1) as numpy arrays."""
import json

import h5py
import numpy as np


class Result:
    def __init__(self, path):
        self.path = str(path)
        self.f = h5py.File(self.path, "r")
        self.spec = json.loads(self.f["parameters/resolved_spec"][()])
        self.scene = self.spec["scene"]
        self.status = _s(self.f.attrs.get("status", b""))
        self.diameter = float(self.f["parameters/cell_diameter"][()]) if "parameters/cell_diameter" in self.f else 1.0

    def close(self):
        self.f.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # ---- observables ---------------------------------------------------------------------------
    def observables(self):
        return sorted(self.f["observables"].keys())

    def observable(self, name):
        """(time in h, values) of /observables/NAME."""
        g = self.f["observables/" + name]
        return g["time"][:], g["value"][:]

    def speed(self, t_from, t_to=None):
        """The front speed (um/h): least-squares slope of front_position over [t_from, t_to], and its standard error."""
        t, x = self.observable("front_position")
        sel = (t >= t_from) & (t <= (t[-1] if t_to is None else t_to))
        (slope, _), cov = np.polyfit(t[sel], x[sel], 1, cov=True)
        return slope, float(np.sqrt(cov[0, 0]))

    # ---- cells ---------------------------------------------------------------------------------
    @property
    def frames(self):
        """Snapshot times (h)."""
        if "particles/cells" in self.f:
            return self.f["particles/cells/length/time"][:]
        return self.f["fields/c/time"][:]

    def cells(self, frame=-1):
        """The cells of one snapshot as a dict of arrays (only the cells that exist then):
        x, y (2D), ux, uy, length, id, lineage, frozen, nutrient, growth_rate, and x_unwrapped
        (the periodic strip: x + image * width)."""
        g = self.f["particles/cells"]
        n_frames = g["id/value"].shape[0]
        k = frame % n_frames
        ids = g["id/value"][k]
        n = int(np.sum(ids >= 0))
        pos = g["position/value"][k, :n]
        out = {"time": float(g["id/time"][k]), "id": ids[:n], "x": pos[:, 0]}
        if pos.shape[1] == 2:
            out["y"] = pos[:, 1]
            ori = g["orientation/value"][k, :n]
            out["ux"], out["uy"] = ori[:, 0], ori[:, 1]
        for name in ("length", "lineage", "frozen", "nutrient", "growth_rate"):
            if name in g:
                out[name] = g[name + "/value"][k, :n]
        if "image" in g:
            width = self.f["particles/cells/box/edges"][0]
            out["x_unwrapped"] = out["x"] + g["image/value"][k, :n, 0] * width
        return out

    # ---- fields --------------------------------------------------------------------------------
    def nutrient(self, frame=-1):
        """The 2D nutrient field of one snapshot: (c as (ny, nx), x of its columns, y of its rows)."""
        g = self.f["fields/nutrient"]
        k = frame % g["value"].shape[0]
        ny, nx = g["shape/value"][k]
        x0, y0 = g["origin/value"][k]
        h = float(g["spacing"][()])
        return g["value"][k, :ny, :nx], x0 + (np.arange(nx) + 0.5) * h, y0 + (np.arange(ny) + 0.5) * h

    def profile(self, name, frame=-1):
        """A 1D field (c, rho, v, p) of one snapshot: (x of the nodes, values)."""
        g = self.f["fields/" + name]
        k = frame % g["value"].shape[0]
        v = g["value"][k]
        h = float(g["spacing"][()])
        return (np.arange(v.size) + 0.5) * h, v

    # ---- plots ---------------------------------------------------------------------------------
    def plot_front(self, ax=None):
        import matplotlib.pyplot as plt
        ax = ax or plt.gca()
        t, x = self.observable("front_position")
        ax.plot(t, x)
        ax.set_xlabel("t (h)")
        ax.set_ylabel("front position (um)")
        ax.set_title("%s: front" % self.scene)
        return ax

    def plot_snapshot(self, frame=-1, ax=None, color="growth_rate"):
        """The cells of one snapshot as rods coloured by a per-cell array, the nutrient beneath."""
        import matplotlib.pyplot as plt
        from matplotlib.collections import LineCollection
        ax = ax or plt.gca()
        c = self.cells(frame)
        if "fields/nutrient" in self.f:
            field, xs, ys = self.nutrient(frame)
            ax.pcolormesh(xs, ys, field, cmap="Blues_r", shading="nearest", vmin=0)
        if "y" in c:
            a = 0.5 * (c["length"] - self.diameter)
            seg = np.stack([np.stack([c["x"] - a * c["ux"], c["y"] - a * c["uy"]], 1),
                            np.stack([c["x"] + a * c["ux"], c["y"] + a * c["uy"]], 1)], 1)
            lines = LineCollection(seg, array=c.get(color), cmap="viridis", capstyle="round")
            ax.add_collection(lines)
            ax.set_aspect("equal")
            ax.autoscale_view()
            ax.figure.colorbar(lines, ax=ax, label=color)
            # Rods as wide as a cell: the line width in points that spans one diameter (once the
            # layout, the colour bar included, is final).
            ax.figure.canvas.draw()
            px = ax.transData.transform((self.diameter, 0))[0] - ax.transData.transform((0, 0))[0]
            lines.set_linewidth(max(0.3, 0.9 * px * 72.0 / ax.figure.dpi))
        else:
            ax.scatter(c["x"], np.zeros_like(c["x"]), c=c.get(color), s=4)
        ax.set_title("%s: t = %.3g h, %d cells" % (self.scene, c["time"], len(c["x"])))
        ax.set_xlabel("x (um)")
        return ax


def _s(v):
    return v.decode() if isinstance(v, bytes) else str(v)

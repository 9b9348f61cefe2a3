#!/usr/bin/python3
"""A checker of the H5MD 1.1 rules (and its units module 1.0), run on a result file of every scene.

  check_h5md.py COLONY EXAMPLES WORKDIR      runs a short spec of each scene and checks each file
  check_h5md.py --file F.h5 [...]            checks the given files

Generic rules (the H5MD 1.1 specification, nongnu.org/h5md):
  * /h5md: version Integer[2] = (1, x); author with name (a scalar fixed-length string, optional
    email of the form a@b.c); creator with name and version (scalar fixed-length strings).
  * /h5md/modules/*: each a version Integer[2]; units: a scalar string attribute system.
  * every time-dependent element (a group holding a value dataset): step Integer, either
    [variable] matching value's first dimension and increasing, or a scalar (fixed storage, offset
    attribute optional); time, if present, the same shape as step, Float or Integer, increasing.
  * every /particles/<group> holds box: dimension a scalar Integer attribute D, boundary a
    fixed-length String[D] of "periodic" / "none", edges Float/Integer [D] or [D][D] (or a
    time-dependent element of those); position and image values [variable][N][D]; id, species
    Integer; id's fill value, if any, marks absent particles only at the end of a row.
  * units: every unit attribute is a scalar fixed-length ASCII string obeying the grammar (unit
    factors separated by one space; at most one leading number, an integer or decimal optionally
    raised by +n/-n; symbols of the SI system with an SI prefix, each once, with an optional
    non-zero signed power). On an element, units sit on value and time, never on step.
Our own contract on top (a unit wherever the quantity has one): the datasets listed in EXPECTED
carry these units, and every time dataset says "3600 s" (hours).
Exits 1 and lists every violation.
"""
import json
import os
import re
import subprocess
import sys

import h5py
import numpy as np

SI_UNITS = {"m", "kg", "g", "s", "A", "K", "mol", "cd", "rad", "sr", "Hz", "N", "Pa", "J", "W", "C", "V", "F",
            "ohm", "S", "Wb", "T", "H", "degC", "lm", "lx", "Bq", "Gy", "Sv", "kat"}
PREFIXES = ["da", "E", "P", "T", "G", "M", "k", "h", "d", "c", "m", "u", "n", "p", "f", "a"]
HOURS = "3600 s"
PER_HOUR = "0.00027777777777777778"
EXPECTED = {
    "particles/cells/position/value": "um",
    "particles/cells/length/value": "um",
    "particles/cells/box/edges": "um",
    "particles/cells/growth_rate/value": PER_HOUR + " s-1",
    "observables/front_position/value": "um",
    "observables/roughness/value": "um+2",
    "observables/width/value": "um",
    "observables/biomass/value": "um+2",
    "observables/speed/value": PER_HOUR + " um s-1",
    "observables/active_layer_width/value": "um",
    "observables/dt/value": HOURS,
    "observables/front_profile/value": "um",
    "fields/nutrient/origin/value": "um",
    "fields/nutrient/spacing": "um",
    "fields/v/value": PER_HOUR + " um s-1",
    "fields/p/value": "Pa",
    "parameters/cell_diameter": "um",
}


def symbol_ok(sym):
    if sym in SI_UNITS:
        return True
    for p in PREFIXES:
        if sym.startswith(p) and sym[len(p):] in SI_UNITS:
            return True
    return False


def unit_problems(u):
    """Why the unit string u breaks the units module's grammar ([] if it does not)."""
    if u == "" or u != u.strip() or "  " in u:
        return ["empty or badly spaced"]
    out, seen = [], set()
    for k, factor in enumerate(u.split(" ")):
        num = re.fullmatch(r"(\d+(\.\d+)?)([+-]\d+)?", factor)
        if num:
            if k != 0:
                out.append("number %r not first" % factor)
            continue
        m = re.fullmatch(r"([A-Za-z]+)([+-][1-9]\d*)?", factor)
        if not m or not symbol_ok(m.group(1)):
            out.append("unknown unit factor %r" % factor)
            continue
        if m.group(1) in seen:
            out.append("symbol %r twice" % m.group(1))
        seen.add(m.group(1))
    return out


class Checker:
    def __init__(self, path):
        self.path = path
        self.problems = []
        self.f = h5py.File(path, "r")

    def bad(self, where, why):
        self.problems.append("%s: %s: %s" % (os.path.basename(self.path), where, why))

    def fixed_string_attr(self, obj, name, where, scalar=True):
        if name not in obj.attrs:
            self.bad(where, "attribute %s missing" % name)
            return None
        a = obj.attrs.get_id(name)
        t = a.get_type()
        if not isinstance(t, h5py.h5t.TypeStringID) or t.is_variable_str():
            self.bad(where, "attribute %s is not a fixed-length string" % name)
        if scalar and a.shape != ():
            self.bad(where, "attribute %s is not scalar (shape %s)" % (name, a.shape))
        v = obj.attrs[name]
        return v.decode() if isinstance(v, bytes) else v

    def int_attr(self, obj, name, where, shape):
        if name not in obj.attrs:
            self.bad(where, "attribute %s missing" % name)
            return None
        a = obj.attrs.get_id(name)
        if not isinstance(a.get_type(), h5py.h5t.TypeIntegerID):
            self.bad(where, "attribute %s is not an Integer" % name)
        if a.shape != shape:
            self.bad(where, "attribute %s has shape %s, not %s" % (name, a.shape, shape))
        return obj.attrs[name]

    def check_metadata(self):
        if "h5md" not in self.f:
            self.bad("/", "no h5md group")
            return
        h = self.f["h5md"]
        v = self.int_attr(h, "version", "/h5md", (2,))
        if v is not None and tuple(v) != (1, 1):
            self.bad("/h5md", "version %s, not (1, 1)" % (tuple(v),))
        for g, names in (("author", ["name"]), ("creator", ["name", "version"])):
            if g not in h:
                self.bad("/h5md", "no %s group" % g)
                continue
            for n in names:
                s = self.fixed_string_attr(h[g], n, "/h5md/" + g)
                if s is not None and not s.strip():
                    self.bad("/h5md/" + g, "%s is empty" % n)
            if g == "author" and "email" in h[g].attrs:
                e = self.fixed_string_attr(h[g], "email", "/h5md/author")
                if e and not re.fullmatch(r"[^@\s]+@[^@\s]+\.[^@\s]+", e):
                    self.bad("/h5md/author", "email %r is not of the form email@domain.tld" % e)
        for name, mod in h.get("modules", {}).items():
            self.int_attr(mod, "version", "/h5md/modules/" + name, (2,))
            if name == "units":
                self.fixed_string_attr(mod, "system", "/h5md/modules/units")

    def elements(self):
        """Every time-dependent element: (path, group)."""
        out = []

        def visit(name, obj):
            if isinstance(obj, h5py.Group) and "value" in obj and isinstance(obj["value"], h5py.Dataset):
                out.append((name, obj))
        self.f.visititems(visit)
        return out

    def check_element(self, name, g):
        value = g["value"]
        if "step" not in g:
            self.bad(name, "no step")
            return
        step = g["step"]
        if not np.issubdtype(step.dtype, np.integer):
            self.bad(name + "/step", "not Integer")
        if step.shape == ():
            if "time" in g and g["time"].shape != ():
                self.bad(name + "/time", "fixed step but time is not scalar")
        else:
            if len(step.shape) != 1 or step.shape[0] != value.shape[0]:
                self.bad(name, "step %s does not match value %s" % (step.shape, value.shape))
            s = step[:]
            if len(s) > 1 and not np.all(np.diff(s) > 0):
                self.bad(name + "/step", "not increasing")
            if "time" in g:
                t = g["time"]
                if t.shape != step.shape:
                    self.bad(name + "/time", "shape %s, step %s" % (t.shape, step.shape))
                elif not (np.issubdtype(t.dtype, np.floating) or np.issubdtype(t.dtype, np.integer)):
                    self.bad(name + "/time", "neither Float nor Integer")
                elif len(t) > 1 and not np.all(np.diff(t[:]) > 0):
                    self.bad(name + "/time", "not increasing")
        if "unit" in step.attrs:
            self.bad(name + "/step", "a step has no unit")

    def check_particles(self):
        for gname, grp in self.f.get("particles", {}).items():
            where = "/particles/" + gname
            if "box" not in grp:
                self.bad(where, "no box")
                continue
            box = grp["box"]
            D = self.int_attr(box, "dimension", where + "/box", ())
            if D is None:
                continue
            D = int(D)
            if "boundary" not in box.attrs:
                self.bad(where + "/box", "no boundary")
            else:
                t = box.attrs.get_id("boundary").get_type()
                if not isinstance(t, h5py.h5t.TypeStringID) or t.is_variable_str():
                    self.bad(where + "/box", "boundary is not fixed-length strings")
                b = [x.decode() if isinstance(x, bytes) else x for x in box.attrs["boundary"]]
                if len(b) != D or any(x not in ("periodic", "none") for x in b):
                    self.bad(where + "/box", "boundary %s for dimension %d" % (b, D))
                if any(x == "periodic" for x in b) and "edges" not in box:
                    self.bad(where + "/box", "periodic but no edges")
            if "edges" in box:
                e = box["edges"]
                shape = e["value"].shape[1:] if isinstance(e, h5py.Group) else e.shape
                if shape not in ((D,), (D, D)):
                    self.bad(where + "/box/edges", "shape %s for dimension %d" % (shape, D))
            for el in ("position", "image", "velocity", "force"):
                if el in grp:
                    v = grp[el]["value"] if isinstance(grp[el], h5py.Group) else grp[el]
                    if v.shape[-1] != D:
                        self.bad(where + "/" + el, "last dimension %d, box dimension %d" % (v.shape[-1], D))
            if "image" in grp and not np.issubdtype(grp["image/value"].dtype, np.integer):
                self.bad(where + "/image", "not Integer")
            if "id" in grp:
                v = grp["id/value"] if isinstance(grp["id"], h5py.Group) else grp["id"]
                if not np.issubdtype(v.dtype, np.integer):
                    self.bad(where + "/id", "not Integer")
                fill = v.fillvalue
                rows = v[:] if v.ndim == 2 else v[None, :]
                for k, row in enumerate(rows):
                    absent = row == fill
                    if absent.any() and not absent[np.argmax(absent):].all():
                        self.bad(where + "/id", "frame %d: fill value inside the row" % k)
                        break

    def check_units(self):
        if "units" not in self.f.get("h5md/modules", {}):
            self.bad("/h5md", "no units module (its unit attributes would mean nothing)")

        def visit(name, obj):
            if "unit" in obj.attrs:
                u = self.fixed_string_attr(obj, "unit", "/" + name)
                if u is not None:
                    try:
                        u.encode("ascii")
                    except UnicodeEncodeError:
                        self.bad("/" + name, "unit %r is not ASCII" % u)
                    for p in unit_problems(u):
                        self.bad("/" + name, "unit %r: %s" % (u, p))
            if isinstance(obj, h5py.Dataset) and name.endswith("/time") and "value" in obj.parent:
                u = obj.attrs.get("unit")
                u = u.decode() if isinstance(u, bytes) else u
                if u != HOURS:
                    self.bad("/" + name, "time with unit %r, not %r" % (u, HOURS))
        self.f.visititems(visit)
        for name, unit in EXPECTED.items():
            if name in self.f:
                got = self.f[name].attrs.get("unit")
                got = got.decode() if isinstance(got, bytes) else got
                if got != unit:
                    self.bad("/" + name, "unit %r, expected %r" % (got, unit))

    def run(self):
        self.check_metadata()
        for name, g in self.elements():
            self.check_element("/" + name, g)
        self.check_particles()
        self.check_units()
        self.f.close()
        return self.problems


def self_test():
    """The checker itself must catch what it claims to (a checker that passes everything is no test)."""
    assert unit_problems("um") == [] and unit_problems("3600 s") == [] and unit_problems("um+2 s-1") == []
    assert unit_problems("10+3 m") == [] and unit_problems("0.5 um s-1") == []
    assert unit_problems("h") and unit_problems("um/h") and unit_problems("s 3600")  # h: the hecto prefix, no unit
    assert unit_problems("um um") and unit_problems("furlong") and unit_problems("um  s-1") and unit_problems("um+0")


def main():
    self_test()
    if sys.argv[1:2] == ["--file"]:
        files = sys.argv[2:]
    else:
        colony, examples, work = sys.argv[1:4]
        os.makedirs(work, exist_ok=True)
        files = []
        stops = {"strip2d": {"time": 0.1}, "radial2d": {"cells": 300}, "vertical2d": {"time": 0.5, "cells": 200},
                 "agents1d": {"time": 0.3}, "continuum1d-incompressible": {"time": 0.3},
                 "continuum1d-compressible": {"time": 0.3}}
        for scene, stop in stops.items():
            spec = json.load(open(os.path.join(examples, scene + ".json")))
            spec["stop"] = stop
            spec.setdefault("output", {})["author"] = "A. Tester"
            p = os.path.join(work, scene + ".json")
            json.dump(spec, open(p, "w"))
            out = os.path.join(work, scene + ".h5")
            subprocess.run([colony, "run", p, "-o", out, "--quiet", "--threads", "1"], check=True)
            files.append(out)
    problems = []
    for f in files:
        problems += Checker(f).run()
    for p in problems:
        print("H5MD:", p)
    if problems:
        sys.exit(1)
    print("H5MD 1.1 and units 1.0: %d files conform" % len(files))


if __name__ == "__main__":
    main()

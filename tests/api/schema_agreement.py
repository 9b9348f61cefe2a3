#!/usr/bin/python3
"""The published JSON Schema and `colony validate` agree on every spec.

Draws random and boundary run specs for every scene (values inside and just outside each range,
wrong types, integral floats for integers, nulls, enum values of other scenes, fields of other
scenes, unknown fields) and checks each with Debian's python3-jsonschema (Draft 2020-12) against
`colony schema` and with `colony validate --jsonl`. They must agree, except where the checker
refuses a spec for a rule the schema lists under x-cross-field-rules (a check across fields, or
against the runner's limits, that no JSON Schema can state). Usage: schema_agreement.py COLONY
"""
import json
import random
import subprocess
import sys

from jsonschema import Draft202012Validator

colony = sys.argv[1]
count = int(sys.argv[2]) if len(sys.argv) > 2 else 400  # per scene
schema = json.loads(subprocess.run([colony, "schema"], check=True, capture_output=True, text=True).stdout)
Draft202012Validator.check_schema(schema)
validator = Draft202012Validator(schema)
cross_rules = set(schema["x-cross-field-rules"])
scenes = schema["properties"]["scene"]["enum"]
scene_schemas = {
    sc: Draft202012Validator(json.loads(subprocess.run([colony, "schema", "--scene", sc], check=True,
                                                       capture_output=True, text=True).stdout))
    for sc in scenes
}

# Every field with its (top-level) schema: [(section or None, name, property schema)].
fields = []
for name, prop in schema["properties"].items():
    if name in ("params", "numerics", "stop", "output"):
        for sub, sp in prop["properties"].items():
            fields.append((name, sub, sp))
    elif name != "derived":
        fields.append((None, name, prop))

rng = random.Random(20261218)


def types_of(prop):
    t = prop.get("type")
    return t if isinstance(t, list) else [t]


def good_number(prop, integer):
    lo = prop.get("minimum", prop.get("exclusiveMinimum", -1e6))
    hi = prop.get("maximum", 1e6)
    if lo > 0 and hi / lo > 100 and rng.random() < 0.7:  # log-uniform over wide ranges
        import math
        x = math.exp(rng.uniform(math.log(lo), math.log(hi)))
    else:
        x = rng.uniform(lo, hi)
    if "exclusiveMinimum" in prop and x <= prop["exclusiveMinimum"]:
        x = prop["exclusiveMinimum"] + abs(prop["exclusiveMinimum"]) * 1e-6 + 1e-9
    return round(x) if integer else x


def value_for(prop):
    """A value near the interesting places of a property: inside, at and past its bounds, of another type."""
    ts = types_of(prop)
    r = rng.random()
    if r < 0.06:
        return rng.choice([None, True, "text", [], {}, 3, 2.5])
    if "enum" in prop:
        pool = prop["enum"] + ["explicit_euler", "implicit_euler", "rkc2", "ros2", "quasi_static", "strip3d"]
        return rng.choice(prop["enum"]) if r < 0.8 else rng.choice(pool)
    if "maxLength" in prop:  # free text
        n = prop["maxLength"]
        return rng.choice(["", "Ada Lovelace", "x" * n, "x" * (n + 1), "tab\there", "caf\u00e9", "a" * rng.randint(0, n + 2)])
    if "boolean" in ts:
        return rng.random() < 0.5
    integer = "integer" in ts
    if "null" in ts and r < 0.15:
        return None
    bounds = []
    for key in ("minimum", "exclusiveMinimum", "maximum"):
        if key in prop:
            b = prop[key]
            bounds += [b, b * (1 + 1e-9) + 1e-12, b * (1 - 1e-9) - 1e-12]
    if bounds and r < 0.35:
        x = rng.choice(bounds)
        return float(round(x)) if integer and rng.random() < 0.5 else (round(x) if integer else x)
    x = good_number(prop, integer)
    if integer and rng.random() < 0.15:
        return float(x) if rng.random() < 0.7 else x + 0.5  # 3.0 is an integer, 3.5 is not
    return x


def draw(scene):
    spec = {}
    if scene != "strip2d" or rng.random() < 0.5:
        spec["scene"] = scene
    own = [f for f in fields if f[1] != "scene" and (not f[2].get("x-scenes") or scene in f[2]["x-scenes"])]
    other = [f for f in fields if f[1] != "scene" and f not in own]
    picked = rng.sample(own, k=min(len(own), rng.choice([0, 1, 2, 3, 5, 8])))
    if other and rng.random() < 0.1:
        picked.append(rng.choice(other))
    for section, name, prop in picked:
        target = spec if section is None else spec.setdefault(section, {})
        target[name] = value_for(prop)
    if rng.random() < 0.05:
        # k and beta both, consistent (beta = k rho0 / (phi c0), rho0 = 1): the checker accepts
        # them as the schema does; an inconsistent pair is the k-beta rule.
        p = spec.setdefault("params", {})
        phi = p["phi"] if isinstance(p.get("phi"), (int, float)) and not isinstance(p.get("phi"), bool) and 0 < p["phi"] <= 1e4 else 10
        c0 = p["c0"] if isinstance(p.get("c0"), (int, float)) and not isinstance(p.get("c0"), bool) and 0 < p["c0"] <= 1e6 else 1
        p["phi"], p["c0"] = phi, c0
        p["beta"] = rng.choice([0.1, 0.5, 0.9, 1.7, 3.0])
        consistent = rng.random() < 0.8
        p["k"] = p["beta"] * phi * c0 * (1 if consistent else 1.5)
        if consistent:
            spec["__consistent_pair"] = True
    if rng.random() < 0.03:
        spec.setdefault("params", {})["unknown_field"] = 1
    if rng.random() < 0.03:
        spec["derived"] = rng.choice([{"x": 1}, 5])
    return spec


specs = [(sc, draw(sc)) for sc in scenes for _ in range(count)]
consistent = [s.pop("__consistent_pair", False) for _, s in specs]
lines = "".join(json.dumps(s) + "\n" for _, s in specs)
out = subprocess.run([colony, "validate", "--jsonl"], input=lines, check=True, capture_output=True, text=True).stdout
verdicts = [json.loads(line) for line in out.splitlines()]
assert len(verdicts) == len(specs), (len(verdicts), len(specs))

passed = failed = 0
stats = {sc: {"valid": 0, "schema_invalid": 0, "cross_field": 0} for sc in scenes}
for (scene, spec), v, pair in zip(specs, verdicts, consistent):
    schema_ok = validator.is_valid(spec)
    scene_ok = scene_schemas[scene].is_valid(spec)
    problems = []
    if schema_ok != scene_ok:
        problems.append(f"the full schema says {schema_ok}, the {scene} schema {scene_ok}")
    if schema_ok and not v["valid"] and v["rule"] not in cross_rules:
        problems.append(f"schema accepts, checker refuses with no cross-field rule: {v['field']}: {v['reason']}")
    if pair and not v["valid"] and v["rule"] == "k-beta":
        problems.append(f"a consistent k and beta pair refused: {v['reason']}")
    if not schema_ok and v["valid"]:
        first = next(iter(validator.iter_errors(spec)))
        problems.append(f"schema refuses ({'/'.join(map(str, first.absolute_path))}: {first.message}), checker accepts")
    if problems:
        failed += 1
        if failed <= 20:
            print("DISAGREE", json.dumps(spec), "|", "; ".join(problems))
    else:
        passed += 1
    s = stats[scene]
    s["valid" if v["valid"] else "schema_invalid" if not schema_ok else "cross_field"] += 1

for sc, s in stats.items():
    print(f"{sc}: {s['valid']} valid, {s['schema_invalid']} refused by both, {s['cross_field']} refused by a cross-field rule")
    # The draw must reach both sides of the boundary for every scene, or agreement means nothing.
    if s["valid"] < count // 10 or s["schema_invalid"] < count // 10:
        print(f"FAIL {sc}: too few valid or invalid specs drawn to test agreement")
        failed += 1
print(f"{passed} passed, {failed} failed")
sys.exit(1 if failed else 0)

#!/usr/bin/env bash
# Side by side: radial2d to 3e4 cells with the defaults, without freezing, and without freezing
# with growth updated every mechanics step (the engine before growth got its own clock).
set -euo pipefail
cd "$(dirname "$0")/.."
for s in default nofreeze nofreeze_growth_every_step; do
  echo "== $s"
  build/bin/bench_growth --spec bench/specs/radial_3e4_$s.json --cells 30000 --at 30000 | grep -E "^ +[0-9]|^# grew|^# stage|^# mech"
done

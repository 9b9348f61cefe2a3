#!/usr/bin/env bash
# The command-line contract: exit codes, messages on stderr, no output file on bad input,
# a file with status "unstable" (exit 3) for a run that blows up.
set -u
colony=$1
examples=$2
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
fail=0
pass=0
check() {  # name expected_code actual_code
  if [ "$2" = "$3" ]; then pass=$((pass + 1)); else echo "FAIL $1: exit $3, expected $2"; fail=$((fail + 1)); fi
}

"$colony" schema > "$dir/schema.json"; check schema 0 $?
grep -q '"additionalProperties": false' "$dir/schema.json"; check schema-content 0 $?

for ex in "$examples"/*.json; do
  case "$(basename "$ex")" in
    sweep_*) "$colony" sweep "$ex" --dry-run > /dev/null; check "sweep-dry-run-$(basename "$ex")" 0 $? ;;
    *) "$colony" validate "$ex" > /dev/null; check "validate-$(basename "$ex")" 0 $? ;;
  esac
done

# colony sweep: every run, the summary; the same command again keeps the finished runs; a bad
# run is named before anything runs (exit 2, no folder).
cat > "$dir/sweep.json" <<'EOF'
{"base": {"scene": "agents1d", "params": {"beta": 0.7}, "numerics": {"domain_length": 300},
          "stop": {"time": 0.3}, "output": {"metrics_interval": 0.01, "snapshot_interval": 0.1}},
 "axes": [{"field": "params.E", "values": [1e6, 4e6]}], "seeds": 2}
EOF
"$colony" sweep "$dir/sweep.json" --out "$dir/sw" --quiet 2> /dev/null; check sweep 0 $?
[ "$(grep -c ',successful,' "$dir/sw/summary.csv")" = 4 ] && [ -s "$dir/sw/aggregate.csv" ] && [ -s "$dir/sw/chart.svg" ]
check sweep-summary 0 $?
[ "$(ls "$dir"/sw/runs/*.h5 | wc -l)" = 4 ]; check sweep-files 0 $?
"$colony" sweep "$dir/sweep.json" --out "$dir/sw" 2> "$dir/err.txt"; check sweep-again 0 $?
[ "$(grep -c 'done before' "$dir/err.txt")" = 4 ]; check sweep-again-keeps-runs 0 $?
sed 's/4e6/-4e6/' "$dir/sweep.json" > "$dir/badsweep.json"
"$colony" sweep "$dir/badsweep.json" --out "$dir/bad-sw" 2> "$dir/err.txt"; check sweep-bad-run 2 $?
grep -q 'children\[2\].params.E' "$dir/err.txt" && [ ! -e "$dir/bad-sw" ]; check sweep-bad-run-named 0 $?
"$colony" sweep "$dir/badsweep.json" --out "$dir/sw" 2> "$dir/err.txt"; check sweep-bad-spec-any-folder 2 $?
sed 's/"seeds": 2/"seeds": 3/' "$dir/sweep.json" > "$dir/other.json"
"$colony" sweep "$dir/other.json" --out "$dir/sw" 2> "$dir/err.txt"; check sweep-other-spec-same-folder 2 $?
grep -q 'holds another sweep' "$dir/err.txt"; check sweep-other-spec-message 0 $?
"$colony" validate "$examples/strip2d.json" > "$dir/resolved.json"; check validate 0 $?
grep -q '"beta": 0.5' "$dir/resolved.json"; check validate-content 0 $?

echo '{"params": {"E": -5}}' > "$dir/bad.json"
"$colony" run "$dir/bad.json" -o "$dir/bad.h5" 2> "$dir/err.txt"; check bad-range 2 $?
grep -q 'params.E: must be > 0' "$dir/err.txt"; check bad-range-message 0 $?
[ ! -e "$dir/bad.h5" ] && [ -z "$(ls "$dir" | grep 'bad.h5')" ]; check bad-no-file 0 $?

echo '{"params": {"E": 1e6,}}' > "$dir/malformed.json"
"$colony" run "$dir/malformed.json" -o "$dir/m.h5" 2> "$dir/err.txt"; check malformed 2 $?
grep -q 'malformed JSON' "$dir/err.txt"; check malformed-message 0 $?

# Numbers a double cannot hold and hostile nesting: exit 2 naming the field, never exit 1.
echo '{"params": {"phi": 1e400}}' > "$dir/huge.json"
"$colony" validate "$dir/huge.json" > /dev/null 2> "$dir/err.txt"; check number-overflow 2 $?
grep -q 'params.phi: the number 1e400 is out of range' "$dir/err.txt"; check number-overflow-message 0 $?
printf '{"derived": %s%s}' "$(printf '[%.0s' $(seq 5000))" "$(printf ']%.0s' $(seq 5000))" > "$dir/deep.json"
"$colony" validate "$dir/deep.json" > /dev/null 2> "$dir/err.txt"; check deep-nesting 2 $?
grep -q 'nested deeper than' "$dir/err.txt"; check deep-nesting-message 0 $?
# The stop condition the spec names ends the run (stop.time did default to 1 h beside it).
echo '{"stop": {"cells": 1000}}' > "$dir/cells.json"
"$colony" validate "$dir/cells.json" | grep -q '"time": null'; check named-stop-only 0 $?

"$colony" run "$dir/missing.json" -o "$dir/x.h5" 2> /dev/null; check missing-file 2 $?
"$colony" run "$examples/strip2d.json" 2> /dev/null; check missing-output 2 $?
"$colony" frobnicate 2> /dev/null; check unknown-command 2 $?

cat > "$dir/ok.json" <<'JSON'
{"scene": "radial2d", "seed": 4, "stop": {"cells": 40, "time": 2}, "output": {"metrics_interval": 0.02}}
JSON
"$colony" run "$dir/ok.json" -o "$dir/ok.h5" --threads 2 2> "$dir/err.txt"; check run-ok 0 $?
grep -q 'successful' "$dir/err.txt"; check run-ok-message 0 $?
[ -s "$dir/ok.h5" ] && [ -z "$(ls "$dir" | grep '\.tmp')" ]; check run-ok-file 0 $?

cat > "$dir/unstable.json" <<'JSON'
{"scene": "strip2d", "params": {"width": 30}, "numerics": {"integrator": "explicit_euler", "dt": 2e-4}, "stop": {"time": 0.5}}
JSON
"$colony" run "$dir/unstable.json" -o "$dir/unstable.h5" --quiet 2> "$dir/err.txt"; check unstable 3 $?
grep -q 'unstable' "$dir/err.txt"; check unstable-message 0 $?
[ -s "$dir/unstable.h5" ]; check unstable-file 0 $?

# A safety limit that fires: exit 5, the limit named, the partial result kept.
echo '{"scene": "radial2d", "stop": {"time": 50}}' > "$dir/limit.json"
"$colony" run "$dir/limit.json" -o "$dir/limit.h5" --quiet --max-cells 60 2> "$dir/err.txt"; check limit-reached 5 $?
grep -q 'limit_reached: stopped at the limit of 60 cells (colony run --max-cells' "$dir/err.txt"; check limit-message 0 $?
[ -s "$dir/limit.h5" ]; check limit-file 0 $?
echo '{"scene": "radial2d", "stop": {"cells": 100}}' > "$dir/over.json"
"$colony" run "$dir/over.json" -o "$dir/over.h5" --max-cells 60 2> "$dir/err.txt"; check limit-before-run 2 $?
grep -q 'stop.cells: exceeds the limit of 60 cells' "$dir/err.txt"; check limit-before-run-message 0 $?

# Pictures and movies of a result (colony render); the XDMF sidecar colony run writes beside it.
[ -s "$dir/ok.xmf" ] && grep -q 'ok.h5:/particles/cells/position/value' "$dir/ok.xmf"; check run-writes-xdmf 0 $?
"$colony" render "$dir/ok.h5" -o "$dir/pic.png" 2> /dev/null; check render-png 0 $?
[ "$(ffprobe -v error -show_entries stream=codec_name,width -of csv=p=0 "$dir/pic.png")" = "png,900" ]; check render-png-decodes 0 $?
"$colony" render "$dir/ok.h5" --frame 0 --color lineage --width 400 -o "$dir/pic.svg" 2> /dev/null; check render-svg 0 $?
grep -q '<svg' "$dir/pic.svg"; check render-svg-is-svg 0 $?
"$colony" render "$dir/ok.h5" --color purple -o "$dir/bad.png" 2> "$dir/err.txt"; check render-bad-color 2 $?
grep -q -- '--color must be growth, nutrient, orientation, frozen or lineage' "$dir/err.txt"; check render-bad-color-message 0 $?
"$colony" render "$dir/ok.h5" --frame 9999 -o "$dir/bad.png" 2> "$dir/err.txt"; check render-no-such-frame 2 $?
grep -q 'does not exist' "$dir/err.txt"; check render-no-such-frame-message 0 $?
"$colony" render "$dir/ok.json" -o "$dir/bad.png" 2> /dev/null; check render-not-a-result 2 $?
[ ! -e "$dir/bad.png" ]; check render-nothing-on-error 0 $?
frames=$(/usr/bin/python3 -c "import h5py,sys; print(h5py.File(sys.argv[1])['particles/cells/length/time'].shape[0])" "$dir/ok.h5")
"$colony" render "$dir/ok.h5" --movie --fps 4 -o "$dir/movie.png" 2> /dev/null; check movie-apng 0 $?
[ "$(ffprobe -v error -count_frames -show_entries stream=codec_name,nb_read_frames -of csv=p=0 "$dir/movie.png")" = "apng,$frames" ]; check movie-apng-has-every-frame 0 $?
"$colony" render "$dir/ok.h5" --movie -o "$dir/movie.mp4" 2> /dev/null; check movie-mp4 0 $?
[ "$(ffprobe -v error -count_frames -show_entries stream=codec_name,nb_read_frames -of csv=p=0 "$dir/movie.mp4")" = "h264,$frames" ]; check movie-mp4-has-every-frame 0 $?
"$colony" render "$dir/ok.h5" --movie -o "$dir/movie.gif" 2> /dev/null; check movie-bad-format 2 $?
PATH=/nonexistent "$colony" render "$dir/ok.h5" --movie -o "$dir/nof.mp4" 2> "$dir/err.txt"; check movie-mp4-without-ffmpeg 2 $?
grep -q 'needs ffmpeg' "$dir/err.txt"; check movie-mp4-without-ffmpeg-message 0 $?

echo "cli: $pass passed, $fail failed"
[ "$fail" -eq 0 ]

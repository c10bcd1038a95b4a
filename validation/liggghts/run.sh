#!/usr/bin/env bash
# run.sh -- the 3D reference silo (soft) in LIGGGHTS 3.8, measured by siloflow's
# collector and analyzer: the LIGGGHTS half of the side-by-side validation
# (README.md).
#
#   validation/liggghts/run.sh [OUT] [R ...]      # default OUT validation-runs/liggghts, R = 3 4 5 (in d)
#
# Stages (each skipped when its output is complete, so a second call resumes):
#   0  OUT/plate-R<R>.stl           bottom plate with the hole (bench/liggghts/gen_plate.py)
#   1  OUT/packing.restart          in.fill: pour N grains, settle (aperture closed)
#   2  OUT/runs/R<R>/dump.*.txt     in.discharge at each R from that packing, TDIS seconds,
#                                   a dump every 0.01 s; OUT/runs/R<R>/done once complete
#                                   (PARALLEL runs at once, NP ranks each)
#   3  OUT/liggghts.h5              every run's dumps through `siloflow import-dump` into one
#                                   `siloflow collect --record` (rebuilt when a run is new)
#   4  OUT/liggghts-report/         `siloflow analyze --from OUT/liggghts.h5` (report.json, plots)
# A run whose dumps are incomplete (interrupted) is started again from the packing.
#
# Environment knobs [defaults]:
#   N [20000]       grains               TDIS [1.5]     discharge time per run [s]
#   PARALLEL [2]    LIGGGHTS runs at once NP [1]         MPI ranks per run (and for the fill)
#   NICE [0]        nice level of LIGGGHTS and siloflow (19 on a busy machine)
#   SETTLE_TIME [1.0]  longest fill+settle [s]   SETTLE_SPEED [0.02]  settled below [m/s]
#   TRANSIENT [0.2]  binning.transient_time [s]  MIN_BATCH [0.1]  binning.min_batch_time [s]
#   FILL_ARGS []    extra arguments for in.fill (tests: "-var ins_ztop 0.006 -var tmin 0.03")
#   LIGGGHTS [liggghts]  MPIRUN ["mpirun --allow-run-as-root"]  SILOFLOW [build/siloflow]
# Logs: OUT/fill.log, OUT/runs/R<R>/liggghts.log, OUT/collect.log, OUT/import-R<R>.log,
# OUT/analyze.log.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
B=${SILOFLOW:-$root/build/siloflow}
LIGGGHTS=${LIGGGHTS:-liggghts}
MPIRUN=${MPIRUN:-"mpirun --allow-run-as-root"}
PY=/usr/bin/python3            # Debian's, with numpy (the python3 on PATH may lack it)
N=${N:-20000}
TDIS=${TDIS:-1.5}
PARALLEL=${PARALLEL:-2}
NP=${NP:-1}
NICE=${NICE:-0}
SETTLE_TIME=${SETTLE_TIME:-1.0}
SETTLE_SPEED=${SETTLE_SPEED:-0.02}
TRANSIENT=${TRANSIENT:-0.2}
MIN_BATCH=${MIN_BATCH:-0.1}
DT=5e-6                        # in.fill / in.discharge
DUMP_EVERY=2000                # steps (0.01 s)
CHUNK=400                      # steps between re-insertions (in.discharge)

out=${1:-validation-runs/liggghts}
shift || true
radii=("$@")
[ ${#radii[@]} -gt 0 ] || radii=(3 4 5)
for r in "${radii[@]}"; do  # each R a number of d in (0, 10): the silo radius is 10 d
  [[ $r =~ ^[0-9]+([.][0-9]+)?$ ]] && awk -v r="$r" 'BEGIN { exit !(r > 0 && r < 10) }' ||
    { echo "run.sh: R = '$r': give the aperture radii in d, numbers between 0 and 10 (usage: run.sh [OUT] [R ...])" >&2; exit 2; }
done

command -v "$LIGGGHTS" >/dev/null || { echo "run.sh: '$LIGGGHTS' not found (apt-get install -y liggghts openmpi-bin)" >&2; exit 1; }
[ -x "$B" ] || { echo "run.sh: $B not found (build siloflow first: bash scripts/setup.sh)" >&2; exit 1; }
mkdir -p "$out/runs"
out=$(cd "$out" && pwd)

say() { echo "[$(date +%H:%M:%S)] $*" >&2; }
lig() {  # lig LOG INPUT [-var ...]: LIGGGHTS (NP ranks), screen -> LOG, line-buffered so
         # that an ERROR before MPI_Abort is not lost
  local log=$1 in=$2; shift 2
  local cmd=(stdbuf -oL -eL "$LIGGGHTS" -in "$in" -log none -var here "$here" "$@")
  if [ "$NP" -gt 1 ]; then cmd=($MPIRUN -np "$NP" "${cmd[@]}"); fi
  nice -n "$NICE" "${cmd[@]}" > "$log" 2>&1
}
ndumps=$(awk -v t="$TDIS" -v dt="$DT" -v e="$DUMP_EVERY" 'BEGIN { printf "%d", t / (dt * e) + 0.5 }')
[ "$ndumps" -ge 2 ] || { echo "run.sh: TDIS = $TDIS s gives $ndumps dumps; need at least 2 (0.02 s)" >&2; exit 1; }
nchunks=$(( ndumps * DUMP_EVERY / CHUNK ))
ndump_files=$(( ndumps + 1 ))   # the dump at the opening (step 0) and one per 0.01 s
rlabel() { awk -v r="$1" 'BEGIN { printf "%g", r }'; }

# 0: plates. The hole is a 48-gon whose area is that of the circle of radius R
# (vertices at R sqrt(pi / (24 sin(pi/24))) = 1.001429 R; mid-edge 0.999288 R).
for r in "${radii[@]}"; do
  R=$(rlabel "$r")
  f=$out/plate-R$R.stl
  [ -s "$f" ] && continue
  rv=$(awk -v r="$R" 'BEGIN { pi = atan2(0, -1); printf "%.10g", r * 1e-3 * sqrt(pi / (24 * sin(pi / 24))) }')
  nice -n "$NICE" $PY "$root/bench/liggghts/gen_plate.py" "$f.tmp" --R "$rv" --nseg 48 >&2
  mv "$f.tmp" "$f"
done
# insertion seeds (LIGGGHTS takes only primes > 10000): one per chunk
if [ ! -s "$out/seeds.txt" ] || [ "$(wc -l < "$out/seeds.txt")" -lt $((nchunks + 1)) ]; then
  nice -n "$NICE" $PY "$here/seeds.py" $((nchunks + 10)) > "$out/seeds.txt.tmp"
  mv "$out/seeds.txt.tmp" "$out/seeds.txt"
fi

# 1: fill and settle (aperture closed)
if [ ! -s "$out/packing.restart" ]; then
  say "fill: $N grains, settle until the largest speed < $SETTLE_SPEED m/s (at most $SETTLE_TIME s), $NP rank(s) -> $out/fill.log"
  t0=$(date +%s)
  lig "$out/fill.log" "$here/in.fill" -var N "$N" -var out "$out/packing.restart.tmp" \
      -var settle_time "$SETTLE_TIME" -var settle_speed "$SETTLE_SPEED" ${FILL_ARGS:-} ||
    { echo "run.sh: the fill failed, see $out/fill.log:" >&2; grep -m3 ERROR "$out/fill.log" >&2 || tail -5 "$out/fill.log" >&2; exit 1; }
  got=$(sed -n 's/^FILL inserted N=\([0-9]*\).*/\1/p' "$out/fill.log")
  [ "$got" = "$N" ] || { echo "run.sh: the fill inserted ${got:-no} grains of $N (see $out/fill.log)" >&2; exit 1; }
  mv "$out/packing.restart.tmp" "$out/packing.restart"
  say "$(grep '^FILL' "$out/fill.log" | tr '\n' ' ') ($(( $(date +%s) - t0 )) s)"
fi

# 2: discharge runs
run_complete() {  # run_complete DIR: the run ended and left every dump
  local d=$1
  [ -f "$d/done" ] || return 1
  [ "$(find "$d" -maxdepth 1 -name 'dump.*.txt' | wc -l)" -eq "$ndump_files" ]
}
discharge() {  # discharge R
  local R=$1 d=$out/runs/R$1
  rm -rf "$d"
  mkdir -p "$d"
  local t0; t0=$(date +%s)
  if lig "$d/liggghts.log" "$here/in.discharge" -var in "$out/packing.restart" -var plate "$out/plate-R$R.stl" \
         -var dir "$d" -var tdis "$TDIS" -var seedfile "$out/seeds.txt" &&
     [ "$(find "$d" -maxdepth 1 -name 'dump.*.txt' | wc -l)" -eq "$ndump_files" ]; then
    echo "$(( $(date +%s) - t0 ))" > "$d/done"
    say "R = $R d done ($(cat "$d/done") s): $(grep '^DIS end' "$d/liggghts.log")"
  else
    say "R = $R d FAILED, see $d/liggghts.log: $(grep -m1 ERROR "$d/liggghts.log" || tail -1 "$d/liggghts.log")"
    return 1
  fi
}
todo=()
for r in "${radii[@]}"; do
  R=$(rlabel "$r")
  if run_complete "$out/runs/R$R"; then say "R = $R d: complete, kept"; else todo+=("$R"); fi
done
failed=0
if [ ${#todo[@]} -gt 0 ]; then
  say "discharge ${todo[*]} (d), $TDIS s each ($((ndumps * DUMP_EVERY)) steps, $ndump_files dumps), $PARALLEL at once"
  running=0
  for R in "${todo[@]}"; do
    if [ "$running" -ge "$PARALLEL" ]; then wait -n || failed=1; running=$((running - 1)); fi
    discharge "$R" &
    running=$((running + 1))
  done
  while [ "$running" -gt 0 ]; do wait -n || failed=1; running=$((running - 1)); done
fi
[ "$failed" = 0 ] || { echo "run.sh: some runs failed (above); run again to retry them" >&2; exit 1; }

# 3: the recording (rebuilt when a run or the set of radii changed)
rec=$out/liggghts.h5
want="${radii[*]} tdis=$TDIS transient=$TRANSIENT min_batch=$MIN_BATCH"
stale=0
if [ ! -s "$rec" ] || [ "$(cat "$out/liggghts.h5.runs" 2>/dev/null)" != "$want" ]; then stale=1; fi
for r in "${radii[@]}"; do
  if [ "$out/runs/R$(rlabel "$r")/done" -nt "$rec" ]; then stale=1; fi
done
if [ "$stale" = 1 ]; then
  rm -f "$rec" "$out/liggghts-partial.h5" "$out/liggghts.h5.runs"
  sock=$(mktemp -d /tmp/siloflow-liggghts-XXXXXX)
  binning=(--set "binning.transient_time=$TRANSIENT" --set "binning.min_batch_time=$MIN_BATCH")
  say "import: ${#radii[@]} runs -> $rec"
  nice -n "$NICE" "$B" collect --listen "ipc://$sock/in" --fields "ipc://$sock/f" --requests "ipc://$sock/r" \
    --record "$out/liggghts-partial.h5" --exit-after-runs ${#radii[@]} --set collect.status_seconds=0 \
    "${binning[@]}" > "$out/collect.log" 2>&1 &
  cpid=$!
  for r in "${radii[@]}"; do
    R=$(rlabel "$r")
    Rm=$(awk -v r="$R" 'BEGIN { printf "%.10g", r * 1e-3 }')
    nice -n "$NICE" "$B" import-dump "$out/runs/R$R"/dump.*.txt --dim 3 --d 1e-3 --R "$Rm" --H 1e-2 --dt "$DT" \
      --open-step 0 --run-id "liggghts-R$R" --to "ipc://$sock/in" > "$out/import-R$R.log" 2>&1 ||
      { kill "$cpid" 2>/dev/null; echo "run.sh: import-dump of R = $R d failed, see $out/import-R$R.log" >&2; exit 1; }
  done
  wait "$cpid" || { echo "run.sh: the collector failed, see $out/collect.log" >&2; exit 1; }
  rm -rf "$sock"
  mv "$out/liggghts-partial.h5" "$rec"
  echo "$want" > "$out/liggghts.h5.runs"
  grep -E 'ended:' "$out/collect.log" >&2 || true
fi

# 4: the analysis
say "analyze -> $out/liggghts-report"
nice -n "$NICE" "$B" analyze --from "$rec" --out "$out/liggghts-report" \
  --set "binning.transient_time=$TRANSIENT" --set "binning.min_batch_time=$MIN_BATCH" 2>&1 | tee "$out/analyze.log" >&2
echo "$out/liggghts-report/report.json"

#!/usr/bin/env bash
# run.sh -- LIGGGHTS 3.8 benchmark of the reference silo, end to end.
#
#   bench/liggghts/run.sh            # fill if needed, then the timed runs
#
# Stages (each cached in cache/, redone only when its output is missing):
#   0  gen_plate.py          -> cache/plate.stl, cache/plate_closed.stl
#   1  in.fill + in.stiffen  -> cache/packing.restart  (dense, still, closed)
#   2  in.open               -> cache/flowing.restart  (steady discharge)
#                               cache/flow_rate.txt    (measured W, particles/s)
#   3  in.bench, REPS times on each of NP_LIST ranks, all from
#      cache/flowing.restart; prints one JSON line per rank count (best rep).
#
# Environment knobs (defaults in brackets):
#   STEPS [20000]  timed steps per run      REPS [2]    repetitions per config
#   NP_LIST ["1 2"]  rank counts            N [20000]   particles to pour
#   FILL_NP [2]  ranks for stages 1-2       FORCE [0]   1: redo stages 1-2
#   OPEN_CHUNKS [16]  stage 2 length in 5 ms chunks (flow starts after ~30 ms)
#   CACHE [cache]  where stages 0-3 write
#   LIGGGHTS [liggghts]  MPIRUN ["mpirun --allow-run-as-root"]
# Logs (LIGGGHTS screen output): cache/log.{fill,stiffen,open}.out and
# cache/bench-np<P>-rep<k>.out, with .time (wall user sys) beside each.
set -euo pipefail
cd "$(dirname "$0")"

STEPS=${STEPS:-20000}
REPS=${REPS:-2}
NP_LIST=${NP_LIST:-"1 2"}
N=${N:-20000}
FILL_NP=${FILL_NP:-2}
FORCE=${FORCE:-0}
LIGGGHTS=${LIGGGHTS:-liggghts}
MPIRUN=${MPIRUN:-"mpirun --allow-run-as-root"}
PY=/usr/bin/python3          # Debian's, with numpy (python3 on PATH may lack it)
C=${CACHE:-cache}
OPEN_CHUNKS=${OPEN_CHUNKS:-16}
mkdir -p "$C"

command -v "$LIGGGHTS" >/dev/null || { echo "run.sh: '$LIGGGHTS' not found (apt-get install liggghts openmpi-bin)" >&2; exit 1; }

lig() {  # lig NP NAME INPUT [-var ...]: LIGGGHTS on NP ranks; screen -> NAME.out,
         # "wall user sys" seconds -> NAME.time
  local np=$1 name=$2 in=$3; shift 3
  local cmd=("$LIGGGHTS" -in "$in" -log none "$@")
  if [ "$np" -gt 1 ]; then cmd=($MPIRUN -np "$np" "${cmd[@]}"); fi
  /usr/bin/time -f "%e %U %S" -o "$name.time" "${cmd[@]}" > "$name.out" 2>&1 ||
    { echo "run.sh: LIGGGHTS failed, see $name.out:" >&2; grep -m3 ERROR "$name.out" >&2 || tail -5 "$name.out" >&2; exit 1; }
}

t_start=$(date +%s)
if [ "$FORCE" = 1 ]; then rm -f $C/pour.restart $C/packing.restart $C/flowing.restart $C/flow_rate.txt; fi

# 0: plate meshes
[ -s $C/plate.stl ]        || $PY gen_plate.py $C/plate.stl >&2
[ -s $C/plate_closed.stl ] || $PY gen_plate.py $C/plate_closed.stl --closed >&2

# 1: fill and relax (aperture closed)
if [ ! -s $C/packing.restart ]; then
  rm -f $C/flowing.restart $C/flow_rate.txt
  if [ ! -s $C/pour.restart ]; then
    echo "== stage 1a: pour $N particles at E = 7.2e6 ($FILL_NP ranks)" >&2
    lig "$FILL_NP" $C/log.fill in.fill -var N "$N" -var out $C/pour.restart -var plateC $C/plate_closed.stl
    grep '^FILL' $C/log.fill.out >&2
  fi
  echo "== stage 1b: raise E to 7.2e10 and relax ($FILL_NP ranks)" >&2
  lig "$FILL_NP" $C/log.stiffen in.stiffen -var in $C/pour.restart -var out $C/packing.restart -var plateC $C/plate_closed.stl
  grep -E '^FILL (start|final)' $C/log.stiffen.out >&2
fi

# 2: open the aperture, run to steady discharge
if [ ! -s $C/flowing.restart ]; then
  echo "== stage 2: open the aperture, $OPEN_CHUNKS x 5 ms of discharge ($FILL_NP ranks)" >&2
  lig "$FILL_NP" $C/log.open in.open -var in $C/packing.restart -var out $C/flowing.restart -var nchunk "$OPEN_CHUNKS" -var plate $C/plate.stl
  grep '^OPEN' $C/log.open.out >&2
  # steady flow rate: mean over the last 6 chunks (0.03 s)
  grep '^OPEN chunk' $C/log.open.out | tail -6 | sed 's/.*discharged=\([0-9-]*\).*/\1/' |
    awk '{s+=$1} END {printf "%.0f\n", s/(NR*0.005)}' > $C/flow_rate.txt
fi
W=$(cat $C/flow_rate.txt)
if [ "${W:-0}" -le 0 ]; then
  echo "run.sh: no steady discharge measured in stage 2 (too short, or clogged?); re-inserting at 2600/s" >&2
  W=2600
fi
echo "== steady discharge rate from stage 2: W = $W particles/s (re-insertion rate of the timed runs)" >&2

# 3: timed runs
for np in $NP_LIST; do
  for rep in $(seq 1 "$REPS"); do
    la=$(cut -d' ' -f1 /proc/loadavg)
    echo "$la" > $C/bench-np$np-rep$rep.load
    lig "$np" $C/bench-np$np-rep$rep in.bench -var in $C/flowing.restart -var steps "$STEPS" -var W0 "$W" -var plate $C/plate.stl
    echo "   np=$np rep=$rep (load average before: $la): $(grep -E '^Loop time' $C/bench-np$np-rep$rep.out)" >&2
  done
done

echo "== total run.sh time: $(( $(date +%s) - t_start )) s" >&2

# one JSON line per configuration (best of REPS by loop time); none when nothing was timed
[ -n "${NP_LIST// /}" ] && [ "$REPS" -gt 0 ] || exit 0
$PY - "$C" "$STEPS" "$REPS" "$NP_LIST" "$W" <<'EOF'
import json, re, sys
C, steps, reps, nps, W = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4].split(), float(sys.argv[5])
def parse(path):
    t = open(path).read()
    m = re.search(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps with (\d+) atoms", t)
    r = {"loop_seconds": float(m.group(1)), "ranks": int(m.group(2)),
         "steps": int(m.group(3)), "particles": int(m.group(4))}
    r["breakdown_percent"] = {k.lower(): round(float(v), 2) for k, v in
        re.findall(r"^(Pair|Neigh|Comm|Outpt|Modify|Other)\s+time \(%\) = \S+ \(([0-9.eE+-]+)\)", t, re.M)}
    r["neighbor_list_builds"] = int(re.search(r"Neighbor list builds = (\d+)", t).group(1))
    r["neighbors_per_particle"] = float(re.search(r"Ave neighs/atom = ([0-9.eE+-]+)", t).group(1))
    b = dict(re.findall(r"(\w+)=([0-9.eE+-]+)", re.search(r"^BENCH .*$", t, re.M).group(0)))
    r["particles_start"] = int(b["N0"]); r["discharged"] = int(b["discharged"])
    r["flow_rate_particles_per_s"] = round(int(b["discharged"]) / float(b["sim_time"]), 1)
    return r
for np_ in nps:
    runs = []
    for k in range(1, reps + 1):
        r = parse(f"{C}/bench-np{np_}-rep{k}.out")
        e, u, s = map(float, open(f"{C}/bench-np{np_}-rep{k}.time").read().split()[-3:])
        r["cpu_per_wall"] = round((u + s) / e, 2)   # ~ranks when the cores were ours
        r["loadavg_before"] = float(open(f"{C}/bench-np{np_}-rep{k}.load").read())
        runs.append(r)
    best = min(runs, key=lambda r: r["loop_seconds"])
    out = {"code": "liggghts", "version": "3.8.0", "ranks": best["ranks"],
           "particles": best["particles"], "steps": best["steps"],
           "loop_seconds": best["loop_seconds"],
           "particle_steps_per_second": round(best["particles"] * best["steps"] / best["loop_seconds"]),
           "best_of": reps, "loop_seconds_all": [r["loop_seconds"] for r in runs],
           "breakdown_percent": best["breakdown_percent"],
           "neighbor_list_builds": best["neighbor_list_builds"],
           "neighbors_per_particle": best["neighbors_per_particle"],
           "discharged": best["discharged"],
           "flow_rate_particles_per_s": best["flow_rate_particles_per_s"],
           "reinsert_rate_particles_per_s": W,
           "cpu_per_wall": best["cpu_per_wall"], "loadavg_before": best["loadavg_before"],
           "E": 7.2e10, "dt": 5e-7, "d": 0.001, "H": 0.010, "R": 0.003}
    print(json.dumps(out))
EOF

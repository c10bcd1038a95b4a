#!/usr/bin/env bash
# LIGGGHTS output through the siloflow pipeline: run the reference silo (from
# cache/flowing.restart, made by run.sh) for STEPS steps with a `dump custom`
# every 1000 steps, then stream the dump files into a collector with
# `siloflow import-dump` and print the collector's flow rate.
#   bench/liggghts/import_demo.sh [STEPS]
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
B="$here/../../build/siloflow"
steps="${1:-10000}"
out="$(mktemp -d /tmp/siloflow-liggghts-XXXX)"
[ -f "$here/cache/flowing.restart" ] || { echo "run bench/liggghts/run.sh first (it prepares cache/flowing.restart)" >&2; exit 1; }
sed -e "s#^run             \${steps}#dump            d1 all custom 1000 $out/dump.*.txt id type x y z vx vy vz radius\ndump_modify     d1 pad 8\nrun             \${steps}#" \
  "$here/in.bench" > "$out/in.dump"
(cd "$here" && liggghts -in "$out/in.dump" -var steps "$steps" -log "$out/log.lammps" > "$out/liggghts.out")
grep BENCH "$out/liggghts.out"
"$B" collect --listen "ipc://$out/in" --fields "ipc://$out/f" --requests "ipc://$out/r" --record "$out/rec.h5" \
  --exit-after-runs 1 --set collect.status_seconds=0 --set binning.transient_time=0 > "$out/collect.log" 2>&1 &
"$B" import-dump "$out"/dump.*.txt --dim 3 --d 1e-3 --R 3e-3 --H 1e-2 --dt 5e-7 --run-id liggghts-ref --to "ipc://$out/in"
wait
tail -2 "$out/collect.log"
echo "recording: $out/rec.h5"

#!/usr/bin/env bash
# Side by side on this machine: siloflow and LIGGGHTS 3.8 on the reference silo
# (3D, H = 10 d, R = 3 d, ~20,000 grains, paper material, dt = 5e-7 s, steady
# discharge), 1 and 2 threads / MPI ranks, the same number of steps, back to back.
#   bench/compare.sh [STEPS]      (default 10000)
# Needs build/siloflow (scripts/setup.sh) and LIGGGHTS (apt-get install liggghts
# openmpi-bin). Both prepared states are cached (siloflow: ~/.cache/siloflow/bench,
# LIGGGHTS: bench/liggghts/cache, made by bench/liggghts/run.sh on first use).
set -euo pipefail
cd "$(dirname "$0")/.."
STEPS=${1:-10000}
lig=bench/liggghts
if [ ! -s $lig/cache/flowing.restart ]; then
  STEPS=0 REPS=0 NP_LIST="" bash $lig/run.sh >/dev/null
fi
W=$(cat $lig/cache/flow_rate.txt)
row() { printf '| %-9s | %-7s | %9s | %6s | %12.3g |\n' "$@"; }
echo "| code      | threads | particles | steps  | particle-steps/s |"
echo "|-----------|---------|-----------|--------|------------------|"
for t in 1 2; do
  j=$(build/siloflow bench --dim 3 --particles 20000 --steps "$STEPS" --threads $t 2>/dev/null | tail -1)
  row siloflow "$t" "$(echo "$j" | sed 's/.*"particles":\([0-9]*\).*/\1/')" "$STEPS" \
      "$(echo "$j" | sed 's/.*"particle_steps_per_second":\([0-9.e+]*\).*/\1/')"
  out=$(mktemp)
  ( cd $lig && if [ $t = 1 ]; then liggghts -in in.bench -log none -var in cache/flowing.restart -var steps "$STEPS" \
        -var W0 "$W" -var plate cache/plate.stl; else mpirun --allow-run-as-root -np $t liggghts -in in.bench -log none \
        -var in cache/flowing.restart -var steps "$STEPS" -var W0 "$W" -var plate cache/plate.stl; fi ) >"$out" 2>&1
  line=$(grep "Loop time" "$out")
  secs=$(echo "$line" | awk '{print $4}'); atoms=$(echo "$line" | awk '{print $12}')
  row "liggghts" "$t" "$atoms" "$STEPS" "$(awk -v a="$atoms" -v s="$STEPS" -v t="$secs" 'BEGIN{print a*s/t}')"
  rm -f "$out"
done

#!/usr/bin/env bash
# The cost of a particle-step at N = 1e5 against N = 2e4, back to back (docs/BENCHMARKS.md, "Scale, back to back").
# Needs LIGGGHTS's steady state (bench/liggghts/run.sh) and a prepared 1e5 state (the first 1e5 bench prepares it, ~11 min).
here=$(cd "$(dirname "$0")" && pwd)
bin=${SILOFLOW:-$here/../build/siloflow}; st=$here/liggghts/cache/flowing_state.csv
for T in 1 2; do for rep in 1 2 3 4 5; do
  a=$($bin bench --dim 3 --particles 20000 --steps 3000 --state $st --threads $T 2>/dev/null | tail -1)
  b=$($bin bench --dim 3 --particles 100000 --steps 600 --threads $T 2>/dev/null | tail -1)
  /usr/bin/python3 - "$T" "$rep" "$a" "$b" <<'PY'
import json,sys
T,rep,a,b=sys.argv[1],sys.argv[2],json.loads(sys.argv[3]),json.loads(sys.argv[4])
pa,pb=a["particle_steps_per_second"],b["particle_steps_per_second"]
print(f"T={T} rep={rep} 2e4 {pa:.4g} (c/g {a['contacts_per_grain']:.2f}) 1e5 {pb:.4g} (c/g {b['contacts_per_grain']:.2f}, {b['list_builds']} builds) cost ratio {pa/pb:.2f} per contact {pa*a['contacts_per_grain']/(pb*b['contacts_per_grain']):.2f}")
PY
done; done

#!/usr/bin/env bash
# What moves the 2D k2? (docs/VALIDATION.md, "What moves k2 in 2D"). The quick-2d
# study (studies/quick-2d.toml: H = 30 d, 3,200 grains 10 % polydisperse, E = 7.2e7 Pa,
# R = 6, 8, 10, 12 d, one shared packing, batches of >= 0.1 s) with one physical
# parameter changed per variant: the grains' and walls' friction, the walls' friction
# alone, the restitution, and the height of the packing. Each variant is a whole
# four-radius study, so each gives its own g lambda and k2 with errors (about 0.2 in
# k2); "base" is quick-2d itself, and base-s2, base-s3 (and mu-0.2-s2) the same with
# other fill seeds: the run-to-run scatter the shifts must be read against. One study at
# a time unless PARALLEL=2; run again, it resumes (finished variants are kept). SIMS=N
# runs N sims of a study at once (default 0: one per core).
#
#   validation/k2-sensitivity.sh [OUT] [VARIANT ...]   # default OUT validation-runs/k2-sensitivity
#   /usr/bin/python3 validation/k2-table.py OUT         # g lambda, k2 per variant
#
# Cost: ~10 min of one core per variant (tall: ~20), ~1.8 h in all.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
bin=${SILOFLOW:-$here/../build/siloflow}
out=${1:-validation-runs/k2-sensitivity}
shift || true
PARALLEL=${PARALLEL:-1}
SIMS=${SIMS:-0}
mkdir -p "$out"

# name        grain mu  wall mu  restitution  grains  seed
variants="
base          0.5       0.5      0.8          3200    1
mu-0.2        0.2       0.2      0.8          3200    1
mu-0.8        0.8       0.8      0.8          3200    1
wall-mu-0     0.5       0.0      0.8          3200    1
e-0.5         0.5       0.5      0.5          3200    1
e-0.95        0.5       0.5      0.95         3200    1
tall          0.5       0.5      0.8          6400    1
base-s2       0.5       0.5      0.8          3200    2
base-s3       0.5       0.5      0.8          3200    3
mu-0.2-s2     0.2       0.2      0.8          3200    2
"

write_study() {  # name mu wall_mu e N seed
  sed -e "s/^name = \"quick-2d\"/name = \"$1\"\nparallel = $SIMS/" -e "s/^count = 3200/count = $5/" \
    "$here/../studies/quick-2d.toml"
  cat <<TOML

# validation/k2-sensitivity.sh variant $1: friction $2 (walls $3), restitution $4, $5 grains, seed $6
[sim.run]
seed = $6

[sim.material]
friction = $2
restitution = $4

[sim.wall]
friction = $3
restitution = $4
TOML
}

source "$here/studies.sh"
write_variants "$out" "$variants" "$@"

run_studies k2-sensitivity "$PARALLEL" "$bin" "$out" "${todo[@]}"
/usr/bin/python3 "$here/k2-table.py" "$out"

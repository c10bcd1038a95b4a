#!/usr/bin/env bash
# Softening in 3D (docs/VALIDATION.md, "Softening"): the 3D reference silo of
# validation/liggghts/ (H = 10 d, 20,000 monodisperse grains, LIGGGHTS' damping)
# at R = 5 d, at E = 7.2e8, 7.2e9 and 7.2e10 Pa, dt scaled as E^-2/5 from 5e-6 s
# (the same number of steps per collision). Each variant is a one-run study that
# fills and settles its own packing at its own stiffness (a soft packing stiffened
# in one jump springs up and dilates: FIELD-NOTES) and discharges for TDIS seconds
# (default 1.0, the first 0.2 s left out, batches of >= 0.1 s), as the E = 7.2e7 run
# of siloflow-ref3d.toml does; compare with that study's R = 5 d run. Run again, it
# resumes (finished variants are kept). One at a time unless PARALLEL=2; THREADS=2 gives each sim two threads.
#
#   validation/3d-softening.sh [OUT] [VARIANT ...]   # default OUT validation-runs/3d-softening; all variants
#   /usr/bin/python3 validation/table.py REF3D/report.json OUT/*/report.json --ref ref3d
#
# Cost on one core: E8 ~1 h, E9 ~2.5 h, E10 ~6 h (estimates from 3e6 particle-steps/s).
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
bin=${SILOFLOW:-$here/../build/siloflow}
out=${1:-validation-runs/3d-softening}
shift || true
TDIS=${TDIS:-1.0}
PARALLEL=${PARALLEL:-1}
THREADS=${THREADS:-1}  # threads per sim
mkdir -p "$out"

# name          E [Pa]   dt [s]
variants="
soft3d-E8       7.2e8    2.0e-6
soft3d-E9       7.2e9    7.9e-7
soft3d-E10      7.2e10   3.15e-7
"

write_study() {  # name E dt
  cat <<TOML
# validation/3d-softening.sh variant $1: the 3D reference silo at R = 5 d, E = $2 Pa, dt = $3 s
[study]
name = "$1"
sim_preset = "paper-3d"
radii_d = [5]
discharge_time = $TDIS
threads_per_sim = $THREADS
stop_converged = false
shared_fill = true

[sim.geometry]
silo_radius_d = 10.0

[sim.particles]
count = 20000

[sim.material]
youngs_modulus = $2
shear_modulus = 0.0
damping = "liggghts"

[sim.run]
dt = $3

[sim.stream]
snapshot_interval = 0.01

[binning]
transient_time = 0.2
min_batch_time = 0.1
TOML
}

source "$here/studies.sh"
write_variants "$out" "$variants" "$@"
((${#todo[@]})) || { echo "3d-softening: no variant named $* (known: soft3d-E8 soft3d-E9 soft3d-E10)" >&2; exit 2; }

run_studies 3d-softening "$PARALLEL" "$bin" "$out" "${todo[@]}"

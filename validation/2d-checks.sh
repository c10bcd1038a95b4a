#!/usr/bin/env bash
# The 2D checks of docs/VALIDATION.md at one radius (R = 10 d): softening (E = 7.2e7
# ... 7.2e10 Pa), fill height, silo width, polydispersity and time step. Each variant
# is a one-run `siloflow study` with paper-2d-lab's estimator settings (shared fill,
# 0.2 s start-up left out, batches of at least 0.1 s, up to 2 s, stopped once v_z(0,0)
# and W are known to 1%), two at a time; run again, it resumes (finished variants are
# kept).
#
#   validation/2d-checks.sh [OUT]          # default OUT: validation-runs/2d-checks
#   validation/2d-checks.sh OUT soft-E8    # only the variants named
#   /usr/bin/python3 validation/table.py OUT/*/report.json    # the table
#
# About 3 hours on 2 cores (estimate: the E = 7.2e10 variant alone ~2 h on one core).
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
bin=${SILOFLOW:-$here/../build/siloflow}
out=${1:-validation-runs/2d-checks}
shift || true
mkdir -p "$out"

# name              H/d  grains  E [Pa]   dt [s]   polydispersity
variants="
soft-E10            40   5500    7.2e10   3.15e-7  0.0
soft-E9             40   5500    7.2e9    7.9e-7   0.0
soft-E8             40   5500    7.2e8    2.0e-6   0.0
soft-E7             40   5500    7.2e7    5.0e-6   0.0
dt-half             40   5500    7.2e7    2.5e-6   0.0
half-height         100  14000   7.2e7    5.0e-6   0.0
half-width          50   14000   7.2e7    5.0e-6   0.0
poly10              100  28000   7.2e7    5.0e-6   0.1
"
# dt scales as E^-2/5 (the Hertz collision time): the same number of steps per collision.

write_study() {  # name H N E dt p
  cat <<TOML
# validation/2d-checks.sh variant $1: R = 10 d, H = $2 d, $3 grains, E = $4 Pa, dt = $5 s, polydispersity $6
[study]
name = "$1"
sim_preset = "paper-2d"
radii_d = [10]
discharge_time = 2.0
threads_per_sim = 1
stop_converged = true
shared_fill = true

[sim.geometry]
silo_radius_d = $2

[sim.particles]
count = $3
polydispersity = $6

[sim.material]
youngs_modulus = $4
shear_modulus = 0.0

[sim.run]
dt = $5
settle_time = 0.6

TOML
  lab_estimator_toml
}

source "$here/studies.sh"
write_variants "$out" "$variants" "$@"

# two at a time, in the table's order (longest first)
run_studies 2d-checks 2 "$bin" "$out" "${todo[@]}"
/usr/bin/python3 "$here/table.py" "$out"/*/report.json

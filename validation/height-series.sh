#!/usr/bin/env bash
# Is the 2D lab silo's dependence on the fill height Janssen's (the pressure at the
# orifice, which stops growing once the packing is a few widths deep) or something
# else? The same grains as paper-2d-lab-poly10 (10 % polydisperse, E = 7.2e7 Pa) in a
# silo 4x narrower (H = 25 d, width 50 d; Janssen's length width / (2 mu_w K) ~ 100 d
# with walls at mu 0.5) at R = 6 d (Mankoc's bounds: width >= 2.5 D0 = 30 d and
# D0 + 30 d = 42 d), fill heights from ~50 to ~800 d set by the grain count (~54 grains
# per d of height), walls at mu 0.5 and frictionless. 1.5 s of discharge, not stopped on
# convergence, so that each run can be cut into windows of time
# (validation/height_table.py), and the stress profile of each computed from its snapshots
# (validation/stress_profile.py). Each variant is a one-run `siloflow study`, two at a
# time; run again, it resumes (finished variants are kept).
#
#   validation/height-series.sh [OUT]            # default OUT: validation-runs/height-series
#   validation/height-series.sh OUT h100 h400    # only the variants named
#   /usr/bin/python3 validation/height_table.py OUT    # the table, per window of time
#
# About 1 h on 2 cores for all but h800 (estimate from the grain-seconds of the 2D lab
# studies); h800 alone ~40 min on one core.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
bin=${SILOFLOW:-$here/../build/siloflow}
out=${1:-validation-runs/height-series}
shift || true
mkdir -p "$out"

# name   grains  wall friction  E [Pa]   dt [s]   rolling friction mu_r (grains and walls)
variants="
h100     5400    0.5            7.2e7    5.0e-6   0
h400     21600   0.5            7.2e7    5.0e-6   0
h200     10800   0.5            7.2e7    5.0e-6   0
h50      2700    0.5            7.2e7    5.0e-6   0
s100     5400    0.0            7.2e7    5.0e-6   0
s400     21600   0.0            7.2e7    5.0e-6   0
h800     43200   0.5            7.2e7    5.0e-6   0
e8h100   5400    0.5            7.2e8    2.0e-6   0
e8h400   21600   0.5            7.2e8    2.0e-6   0
r100     5400    0.5            7.2e7    5.0e-6   0.1
r400     21600   0.5            7.2e7    5.0e-6   0.1
r800     43200   0.5            7.2e7    5.0e-6   0.1
q100     5400    0.5            7.2e7    5.0e-6   0.02
q400     21600   0.5            7.2e7    5.0e-6   0.02
"
# The E = 7.2e8 pair asks whether the flow's rise with the pressure above the orifice is
# the grains' softness (overlaps ~ (p / E)^(2/3)): dt as E^-2/5, the same steps per
# collision (2d-checks.sh).
# The r pair asks whether it is the grains' free rolling: round grains roll down a wall
# instead of sliding on it, so the walls carry little friction (mobilised ~0.15-0.2 of
# 0.5 in h800) and screen little of the weight; rolling friction mu_r = 0.1 (contact.law
# hertz_mindlin_rolling, sim/include/siloflow/sim/contact/rolling.hpp) resists that; the q
# pair asks how much of it is needed (mu_r = 0.02).

write_study() {  # name N mu_wall E dt mu_r
  local rolling=""
  if [ "$6" != 0 ]; then
    rolling="rolling_friction = $6"
  fi
  cat <<TOML
# validation/height-series.sh variant $1: H = 25 d, R = 6 d, $2 grains, walls mu $3, E = $4 Pa, dt = $5 s, mu_r $6
[study]
name = "$1"
sim_preset = "paper-2d"
radii_d = [6]
discharge_time = 1.5
threads_per_sim = 1
stop_converged = false
shared_fill = true
checkpoint_snapshots = 40

[sim.geometry]
silo_radius_d = 25.0

[sim.particles]
count = $2
polydispersity = 0.1

[sim.material]
youngs_modulus = $4
shear_modulus = 0.0
$rolling

[sim.wall]
friction = $3
youngs_modulus = $4

[sim.run]
dt = $5
settle_time = 1.0

[sim.contact]
law = "$( [ "$6" != 0 ] && echo hertz_mindlin_rolling || echo hertz_mindlin )"

TOML
  lab_estimator_toml
}

# shellcheck source=validation/studies.sh
source "$here/studies.sh"
write_variants "$out" "$variants" "$@"
run_studies height-series 2 "$bin" "$out" "${todo[@]}"

# Sourced by the validation scripts that run one-run studies (2d-checks.sh,
# 3d-softening.sh, k2-sensitivity.sh).
#
# write_variants OUT VARIANTS [NAME...] writes OUT/NAME.toml for each line of the
# table VARIANTS (whitespace-separated columns, the first the name; blank lines
# skipped) whose name is among the NAMEs (all when none are given), by calling the
# script's own `write_study` with the line's columns, and sets the array `todo` to
# the names written, in the table's order.
write_variants() {
  local out=$1 variants=$2
  shift 2
  local selected=("$@") fields
  todo=()
  while read -ra fields; do
    ((${#fields[@]})) || continue
    local name=${fields[0]}
    if ((${#selected[@]})) && [[ ! " ${selected[*]} " == *" $name "* ]]; then continue; fi
    write_study "${fields[@]}" >"$out/$name.toml"
    todo+=("$name")
  done <<<"$variants"
}

# run_studies TAG PARALLEL BIN OUT NAME... runs
# `BIN study --config OUT/NAME.toml --out OUT/NAME` for each NAME, PARALLEL at once,
# in the order given, each logged to OUT/NAME.log; a failed one is reported and the
# others go on. A finished study is kept by `siloflow study` itself (it resumes).
run_studies() {
  local tag=$1 parallel=$2 bin=$3 out=$4
  shift 4
  run_one() {
    local name=$1
    echo "$tag: $name: started $(date +%T)"
    if OMP_WAIT_POLICY=passive "$bin" study --config "$out/$name.toml" --out "$out/$name" --http off \
        >"$out/$name.log" 2>&1; then
      echo "$tag: $name: done $(date +%T)"
    else
      echo "$tag: $name: FAILED (exit $?; see $out/$name.log)"
    fi
  }
  local running=0 name
  for name in "$@"; do
    run_one "$name" &
    running=$((running + 1))
    if ((running >= parallel)); then wait -n; running=$((running - 1)); fi
  done
  wait
}

# lab_estimator_toml prints paper-2d-lab's snapshot spacing and estimator settings (the
# first 0.2 s left out, batches of at least 0.1 s, v_z(0,0) and W to 1 %), the tail of
# the 2D one-run studies' TOML (2d-checks.sh, height-series.sh).
lab_estimator_toml() {
  cat <<'TOML'
[sim.stream]
snapshot_interval = 0.0025

[binning]
transient_time = 0.2
min_batch_time = 0.1

[analyze]
v0_rel_err = 0.01
W_rel_err = 0.01
min_snapshots = 200
TOML
}

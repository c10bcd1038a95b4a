# Sourced by the validation scripts that run one-run studies (2d-checks.sh,
# 3d-softening.sh): run_studies TAG PARALLEL BIN OUT NAME... runs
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

#!/bin/bash
# Checks deploy/ (docs/deploy.md, "Checking the deploy files"). Usage:
#   bash tests/deploy/check_deploy.sh path/to/siloflow        (ctest: deploy.scripts)
# (a) bash -n, and shellcheck where it is installed, on deploy/**/*.sh and *.sbatch;
# (b) systemd-analyze verify on the unit templates (binary path and EnvironmentFile
#     substituted), then their ExecStart lines, expanded as systemd does with
#     example.env, run for real (collector on 0.0.0.0 with CURVE, analyzer on loopback);
# (c) the Slurm scripts outside Slurm, on this machine: submit.sh with a stand-in sbatch
#     that records each job's options and environment, then the services job and two array
#     tasks (SLURM_ARRAY_TASK_ID=0, 1) run with that environment: the collector binds
#     tcp://0.0.0.0 with keys, the sims connect to 127.0.0.1. Twice: A with an allow-list
#     (and a client whose key is not listed, refused), B with a task stopped by the
#     time-limit signal and started again, resuming from its checkpoint.
# Prints "ok: ..." per check, "skipped: why" for what cannot run here, "FAIL: ..." for
# errors; exits 1 on any failure. SILOFLOW_KEEP_TEST_DIRS=1 keeps the temporary directory.
set -uo pipefail
set -m  # background jobs in their own process groups (cleanup ends each by its id)

[[ $# -ge 1 && -x $1 ]] || { echo "usage: $0 path/to/siloflow" >&2; exit 2; }
BIN=$(readlink -f "$1")
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
T=$(mktemp -d "${TMPDIR:-/tmp}/siloflow-deploy-check.XXXXXX")
export OMP_WAIT_POLICY=passive
failures=0 started=()
t_start=$SECONDS

ok() { echo "ok: $*"; }
bad() { echo "FAIL: $*"; failures=$((failures + 1)); }
skipped() { echo "skipped: $*"; }
step() { printf '\n== %s (%d s)\n' "$*" $((SECONDS - t_start)); }
show() { echo "--- $1 (last lines)"; tail -n "${2:-15}" "$1" 2>/dev/null | sed 's/^/    /'; }

cleanup() {
  local pid i
  for pid in "${started[@]}"; do
    kill -0 "$pid" 2>/dev/null || continue
    kill -TERM -- "-$pid" 2>/dev/null
    i=0
    while kill -0 "$pid" 2>/dev/null && ((i++ < 50)); do sleep 0.2; done
    kill -KILL -- "-$pid" 2>/dev/null
  done
  if ((failures == 0)) && [[ -z ${SILOFLOW_KEEP_TEST_DIRS:-} ]]; then rm -rf "$T"; else echo "kept $T"; fi
}
trap cleanup EXIT
trap 'echo "FAIL: interrupted"; failures=$((failures + 1)); exit 143' TERM INT

# start LOG CMD...: in the background, own process group; the pid is in $last
start() {
  local log=$1
  shift
  "$@" >"$log" 2>&1 &
  last=$!
  started+=("$last")
}
# finish PID SECONDS: waits for PID, sets $rc (124: it ran too long and was stopped)
finish() {
  local pid=$1 t=$(($2 * 5))
  while kill -0 "$pid" 2>/dev/null && ((t-- > 0)); do sleep 0.2; done
  if kill -0 "$pid" 2>/dev/null; then
    kill -TERM -- "-$pid" 2>/dev/null
    sleep 5
    kill -KILL -- "-$pid" 2>/dev/null
    wait "$pid" 2>/dev/null
    rc=124
  else
    wait "$pid"
    rc=$?
  fi
}
# until SECONDS CMD...: true once CMD succeeds (tried every 0.2 s)
until_ok() {
  local t=$(($1 * 5))
  shift
  while ((t-- > 0)); do
    "$@" && return 0
    sleep 0.2
  done
  return 1
}
# three consecutive free TCP ports from 20000 up, away from the services' defaults
port_base() {
  local p i used
  used=$(ss -ltnH 2>/dev/null | awk '{print $4}' | sed 's/.*://')
  for ((i = 0; i < 100; i++)); do
    p=$((20000 + RANDOM % 40000))
    grep -qxE "$p|$((p + 1))|$((p + 2))" <<<"$used" || break
  done
  echo "$p"
}
json_runs() {  # json_runs REPORT: one line per run: id snapshots ended
  python3 -c 'import json,sys
for r in json.load(open(sys.argv[1]))["runs"]: print(r["run_id"], r["snapshots"], str(r["ended"]).lower())' "$1"
}

# ---------------------------------------------------------------------------------------
step "(a) syntax"
mapfile -t scripts < <(find "$ROOT/deploy" "$ROOT/tests/deploy" -type f \( -name '*.sh' -o -name '*.sbatch' \) | sort)
((${#scripts[@]} >= 4)) || bad "found only ${#scripts[@]} scripts under deploy/ and tests/deploy/"
for s in "${scripts[@]}"; do
  if out=$(bash -n "$s" 2>&1); then ok "bash -n ${s#"$ROOT"/}"; else bad "bash -n ${s#"$ROOT"/}: $out"; fi
done
if command -v shellcheck >/dev/null; then
  if out=$(shellcheck -s bash -S warning "${scripts[@]}" 2>&1); then ok "shellcheck -S warning (${#scripts[@]} scripts)"
  else bad "shellcheck:"$'\n'"$out"; fi
else
  skipped "shellcheck is not installed"
fi

# ---------------------------------------------------------------------------------------
step "(b) systemd units"
SD=$T/systemd
mkdir -p "$SD/units" "$SD/etc" "$SD/state" "$SD/cache"
units=(siloflow-collector@.service siloflow-analyzer@.service)
for u in "${units[@]}"; do
  [[ -r $ROOT/deploy/systemd/$u ]] || { bad "deploy/systemd/$u is missing"; continue; }
  sed -e "s#/usr/local/bin/siloflow#$BIN#g" -e "s#^EnvironmentFile=/etc/siloflow/%i.env#EnvironmentFile=$SD/etc/%i.env#" \
    "$ROOT/deploy/systemd/$u" >"$SD/units/$u"
done
# the example env file, made real: keys here, free ports, an analyzer that ends when idle
SP=$(port_base)
sed -e "s#/etc/siloflow/example/#$SD/etc/#g" -e "s#:5870\$#:$SP#" -e "s#:5871\$#:$((SP + 1))#" -e "s#:5872\$#:$((SP + 2))#" \
  -e 's#^SILOFLOW_ANALYZE_ARGS=\(.*\)#SILOFLOW_ANALYZE_ARGS=\1 --no-plots --exit-when-idle 3#' \
  "$ROOT/deploy/systemd/example.env" >"$SD/etc/check.env"
"$BIN" keygen --out "$SD/etc/collector" 2>/dev/null || bad "siloflow keygen failed"
# every variable the units use is set in example.env
for v in $(grep -ho '\${\?SILOFLOW_[A-Z_]*' "${units[@]/#/$ROOT/deploy/systemd/}" | tr -d '${' | sort -u); do
  grep -q "^$v=" "$ROOT/deploy/systemd/example.env" || bad "the units use $v, example.env does not set it"
done
if ! command -v systemd-analyze >/dev/null; then
  skipped "systemd-analyze is not installed (apt-get install systemd)"
else
  # does verify work here at all? a good unit must pass and a broken one be reported
  printf '[Service]\nExecStart=/bin/true\n' >"$SD/units/good-probe.service"
  printf '[Service]\nExecStart=/bin/true\nNoSuchKey=1\n' >"$SD/units/broken-probe.service"
  good=$(cd "$SD/units" && systemd-analyze verify "$SD/units/good-probe.service" 2>&1)
  good_rc=$?
  broken=$(cd "$SD/units" && systemd-analyze verify "$SD/units/broken-probe.service" 2>&1)
  rm -f "$SD/units/"*-probe.service
  if ((good_rc != 0)) || [[ $good == *probe* ]]; then
    skipped "systemd-analyze verify cannot run here: $(head -n 3 <<<"$good")"
  elif [[ $broken != *NoSuchKey* ]]; then
    skipped "systemd-analyze verify reports nothing here, even for a broken unit"
  else
    out=$(cd "$SD/units" && systemd-analyze verify "$SD/units/siloflow-collector@check.service" \
      "$SD/units/siloflow-analyzer@check.service" 2>&1)
    vrc=$?
    # only what it says about our units counts (not the container's own units)
    mine=$(grep -e 'siloflow-' <<<"$out")
    if ((vrc != 0)) || [[ -n $mine ]]; then bad "systemd-analyze verify (status $vrc):"$'\n'"${mine:-$out}"
    else ok "systemd-analyze verify siloflow-collector@check.service siloflow-analyzer@check.service"; fi
  fi
fi
# ExecStart as systemd expands it: ${VAR} one word, $VAR split at spaces, %i %S %C %%
exec_line() {  # exec_line UNIT ENVFILE INSTANCE: prints the argv, one word a line
  local -A env
  local l k v w words
  while IFS= read -r l; do
    [[ $l =~ ^([A-Za-z_][A-Za-z0-9_]*)=(.*)$ ]] || continue
    k=${BASH_REMATCH[1]} v=${BASH_REMATCH[2]}
    [[ $v =~ ^\"(.*)\"$ ]] && v=${BASH_REMATCH[1]}
    env[$k]=$v
  done <"$2"
  read -ra words <<<"$(sed -n 's/^ExecStart=//p' "$1")"
  for w in "${words[@]}"; do
    w=${w//%i/$3} w=${w//%S/$SD/state} w=${w//%C/$SD/cache} w=${w//%%/%}
    if [[ $w =~ ^\$([A-Za-z_][A-Za-z0-9_]*)$ ]]; then
      read -ra v <<<"${env[${BASH_REMATCH[1]}]:-}"
      ((${#v[@]})) && printf '%s\n' "${v[@]}"
    else
      while [[ $w =~ \$\{([A-Za-z_][A-Za-z0-9_]*)\} ]]; do w=${w//"${BASH_REMATCH[0]}"/${env[${BASH_REMATCH[1]}]:-}}; done
      printf '%s\n' "$w"
    fi
  done
}
mapfile -t col_argv < <(exec_line "$SD/units/siloflow-collector@.service" "$SD/etc/check.env" check)
mapfile -t an_argv < <(exec_line "$SD/units/siloflow-analyzer@.service" "$SD/etc/check.env" check)
mkdir -p "$SD/state/siloflow/check" "$SD/cache/siloflow/check"
start "$SD/collector.log" bash -c 'cd "$1" && shift && exec "$@"' - "$SD/state/siloflow/check" "${col_argv[@]}"
col=$last
if until_ok 20 grep -q 'collector: snapshots on' "$SD/collector.log"; then
  ok "collector unit's ExecStart: ${col_argv[*]:1}"
  start "$SD/analyzer.log" env MPLCONFIGDIR="$SD/cache/siloflow/check" "${an_argv[@]}"
  finish "$last" 30
  if ((rc == 0)) && [[ -s $SD/state/siloflow/check/report.json ]]; then ok "analyzer unit's ExecStart: ${an_argv[*]:1}"
  else bad "analyzer unit's ExecStart (status $rc, no report?): ${an_argv[*]}"; show "$SD/analyzer.log"; fi
else
  bad "collector unit's ExecStart did not start: ${col_argv[*]}"
  show "$SD/collector.log"
fi
kill -TERM "$col" 2>/dev/null
finish "$col" 20
if ((rc == 0)) && [[ -e $SD/state/siloflow/check/recording.h5 ]]; then ok "collector stopped by SIGTERM: status 0, recording in the state directory"
else bad "collector after SIGTERM: status $rc, recording $(ls "$SD/state/siloflow/check" 2>&1)"; show "$SD/collector.log"; fi

# ---------------------------------------------------------------------------------------
# (c) Slurm scripts. The stand-in sbatch records each job's options and SILOFLOW_* variables.
mkdir -p "$T/bin" "$T/slurm"
cat >"$T/bin/sbatch" <<'EOF'
#!/bin/bash
n=$(find "$FAKE_SLURM_DIR" -name 'job*.args' | wc -l)
id=$((1001 + n))
printf '%s\n' "$@" >"$FAKE_SLURM_DIR/job$id.args"
env | grep '^SILOFLOW_' >"$FAKE_SLURM_DIR/job$id.env"
echo "$id;checkcluster"
EOF
cat >"$T/bin/scontrol" <<'EOF'
#!/bin/bash
echo "$*" >>"$FAKE_SLURM_DIR/scontrol.log"
EOF
chmod +x "$T/bin/sbatch" "$T/bin/scontrol"
# the tiny study of tests/integration (Study.TwoTinyRunsEndToEnd): 300 grains, a short discharge
tiny=(SILOFLOW_BIN="$BIN" SILOFLOW_RADII="3 4" SILOFLOW_SBATCH="$T/bin/sbatch" FAKE_SLURM_DIR="$T/slurm"
  SILOFLOW_CONNECT_HOST=127.0.0.1 SILOFLOW_BIND_HOST=0.0.0.0 SILOFLOW_THREADS=1
  SILOFLOW_SIM_SET="particles.count=300 geometry.silo_radius_d=12 run.settle_time=0.02 io.progress_seconds=0"
  SILOFLOW_CHECKPOINT_EVERY=5000 SILOFLOW_COLLECT_SET="binning.transient_time=0 collect.status_seconds=0"
  SILOFLOW_ANALYZE_SET="analyze.plots=false analyze.update_seconds=0.5" SILOFLOW_STATUS_SECONDS=5
  SILOFLOW_FINISH_GRACE=5 SILOFLOW_POLL_SECONDS=0.5 SILOFLOW_CONNECT_TIMEOUT=20)
# submit_study LOG VAR=VALUE...: runs submit.sh; sets $services_id, $sweep_id
submit_study() {
  local log=$1
  shift
  env "${tiny[@]}" "$@" bash "$ROOT/deploy/slurm/submit.sh" >"$log" 2>&1
  rc=$?
  services_id=$(sed -n 's/^submit: services job \([0-9]*\):.*/\1/p' "$log")
  sweep_id=$(sed -n 's/^submit: sweep job \([0-9]*\):.*/\1/p' "$log")
}
# job ID LOG VAR=VALUE...: plays Slurm: runs job ID's script with the environment sbatch got
job() {
  local id=$1 log=$2 script
  shift 2
  script=$(tail -n 1 "$T/slurm/job$id.args")
  mapfile -t jobenv <"$T/slurm/job$id.env"
  start "$log" env "${jobenv[@]}" "$@" bash "$script"
}
has() { grep -q -e "$2" "$1" || { bad "$1 does not say '$2'"; show "$1"; return 1; }; }

step "(c) A: submit.sh, allow-list, two tasks and a refused client"
A=$T/a
submit_study "$T/submit-a.log" SILOFLOW_STUDY_DIR="$A" SILOFLOW_ALLOWLIST=1 SILOFLOW_STUDY_NAME=tiny \
  SILOFLOW_PORT="$(port_base)" SILOFLOW_DISCHARGE_TIME=0.2
a_services=$services_id a_sweep=$sweep_id
if ((rc == 0)) && [[ -n $services_id && -n $sweep_id ]]; then ok "submit.sh: services job $services_id, sweep job $sweep_id"
else bad "submit.sh (status $rc)"; show "$T/submit-a.log" 30; exit 1; fi
for f in collector.key collector.pub sim.key sim.pub analyzer.key clients/sim.pub clients/analyzer.pub; do
  [[ -s $A/keys/$f ]] || bad "submit.sh made no $A/keys/$f"
done
[[ $(stat -c %a "$A/keys/collector.key") == 600 ]] || bad "collector.key is not mode 600"
sargs=$T/slurm/job$sweep_id.args
if grep -qx -- "--dependency=after:$services_id" "$sargs" && grep -qx -- '--array=0-1' "$sargs" &&
  grep -qx -- '--signal=B:USR1@120' "$sargs" && grep -q 'siloflow-sweep.sbatch$' "$sargs" &&
  grep -q 'siloflow-services.sbatch$' "$T/slurm/job$services_id.args"; then
  ok "sbatch options: the sweep is --array=0-1 --dependency=after:$services_id"
else
  bad "sbatch options:"$'\n'"$(cat "$T/slurm/job$services_id.args" "$sargs")"
fi
grep -qx "SILOFLOW_CURVE_CLIENTS=$A/keys/clients" "$T/slurm/job$services_id.env" &&
  grep -qx "SILOFLOW_BIN=$BIN" "$T/slurm/job$sweep_id.env" && grep -qx "SILOFLOW_RADII=3 4" "$T/slurm/job$sweep_id.env" &&
  ok "the jobs get the settings (SILOFLOW_BIN, SILOFLOW_RADII, the allow-list)" ||
  bad "the jobs' environment:"$'\n'"$(cat "$T/slurm/job$sweep_id.env")"
pub_before=$(cat "$A/keys/collector.pub")
submit_study "$T/submit-a2.log" SILOFLOW_STUDY_DIR="$A" SILOFLOW_ALLOWLIST=1 SILOFLOW_STUDY_NAME=tiny
[[ $rc == 0 && $(cat "$A/keys/collector.pub") == "$pub_before" ]] && grep -q 'exists, kept' "$T/submit-a2.log" &&
  ok "submit.sh again: the keys are kept" || bad "submit.sh again changed the keys or failed (status $rc)"
# play the first submission's jobs (the second one's are the same and not run)
"$BIN" keygen --out "$T/rogue" 2>/dev/null
job $a_services "$T/a-services.log"
services=$last
if until_ok 30 test -e "$A/endpoints.env"; then
  ok "services: endpoints.env written: $(grep SILOFLOW_LISTEN "$A/endpoints.env")"
else
  bad "services wrote no endpoints.env"
  show "$T/a-services.log"
  show "$A/logs/collect.log"
fi
job $a_sweep "$T/a-task0.log" SLURM_ARRAY_TASK_ID=0
t0=$last
job $a_sweep "$T/a-task1.log" SLURM_ARRAY_TASK_ID=1
t1=$last
job $a_sweep "$T/a-rogue.log" SLURM_ARRAY_TASK_ID=0 SILOFLOW_STUDY_NAME=rogue SILOFLOW_CLIENT_KEY="$T/rogue.key" \
  SILOFLOW_CONNECT_TIMEOUT=3
rogue=$last
for t in 0 1; do
  pid=$([[ $t == 0 ]] && echo "$t0" || echo "$t1")
  finish "$pid" 90
  if ((rc == 0)); then ok "task $t (R = $((t + 3)) d): finished"; else bad "task $t: status $rc"; show "$T/a-task$t.log"; show "$A/logs/tiny-R$((t + 3)).log"; fi
done
finish "$rogue" 60
if ((rc == 3)) && [[ -e $A/runs/rogue-R3.failed ]] && grep -q 'streaming stops' "$A/logs/rogue-R3.log"; then
  ok "a sim whose key is not listed is refused; its task stops it and fails (status 3)"
else
  bad "the refused client's task: status $rc"
  show "$T/a-rogue.log"
fi
grep -q 'collector: refused' "$A/logs/collect.log" && ok "the collector logged the refused client" ||
  bad "the collector did not log the refused client"
finish "$services" 60
if ((rc == 0)); then ok "services: the analyzer ended after 2 runs, the job ended (status 0)"; else bad "services: status $rc"; show "$T/a-services.log" 30; show "$A/logs/analyze.log"; fi
[[ ! -e $A/endpoints.env ]] || bad "endpoints.env is still there after the services ended"
[[ -s $A/recording.h5 ]] && ok "recording: $A/recording.h5" || bad "no recording.h5"
if [[ -s $A/report.json ]] && runs=$(json_runs "$A/report.json"); then
  if [[ $(wc -l <<<"$runs") == 2 && $(grep -c ' true$' <<<"$runs") == 2 ]] && grep -q '^tiny-R3 ' <<<"$runs" && grep -q '^tiny-R4 ' <<<"$runs"; then
    ok "report.json: 2 runs, ended: $(tr '\n' ';' <<<"$runs")"
  else
    bad "report.json runs: $runs"
  fi
else
  bad "no report.json in $A"
fi
[[ -e $A/runs/tiny-R3.done && -e $A/runs/tiny-R4.done ]] || bad "no .done markers"
job $a_sweep "$T/a-again.log" SLURM_ARRAY_TASK_ID=0
finish "$last" 20
((rc == 0)) && grep -q 'finished already' "$T/a-again.log" && ok "a finished task started again does nothing" ||
  bad "a finished task started again: status $rc"

step "(c) B: CURVE without allow-list; a task stopped by the time-limit signal resumes later"
B=$T/b
submit_study "$T/submit-b.log" SILOFLOW_STUDY_DIR="$B" SILOFLOW_STUDY_NAME=tiny SILOFLOW_PORT="$(port_base)" \
  SILOFLOW_DISCHARGE_TIME=0.4
((rc == 0)) || { bad "submit.sh (B): status $rc"; show "$T/submit-b.log"; exit 1; }
grep -q CURVE_CLIENTS "$T/slurm/job$services_id.env" && bad "B: an allow-list without SILOFLOW_ALLOWLIST=1"
job "$services_id" "$T/b-services.log"
services=$last
job "$sweep_id" "$T/b-task0.log" SLURM_ARRAY_TASK_ID=0
t0=$last
# (as a Slurm task: it requeues itself with scontrol, here a stand-in)
job "$sweep_id" "$T/b-task1.log" SLURM_ARRAY_TASK_ID=1 SLURM_JOB_ID=2001 PATH="$T/bin:$PATH" FAKE_SLURM_DIR="$T/slurm"
t1=$last
# once run R4 streams, the signal Slurm sends before the time limit (--signal=B:USR1@120)
if until_ok 60 grep -qs 'run tiny-R4 started' "$B/logs/collect.log"; then
  sleep 0.8
  kill -USR1 "$t1"
else
  bad "run tiny-R4 never reached the collector"
  show "$B/logs/collect.log"
fi
finish "$t1" 60
if ((rc == 75)) && grep -q 'interrupted' "$T/b-task1.log" && [[ -s $B/checkpoints/tiny-R4.h5 && ! -e $B/runs/tiny-R4.done ]]; then
  ok "task 1 stopped by USR1: status 75 (resumable), checkpoint kept"
  grep -qx 'requeue 2001' "$T/slurm/scontrol.log" 2>/dev/null && ok "... and it ran scontrol requeue 2001" ||
    bad "task 1 did not requeue itself (scontrol requeue 2001)"
else
  bad "task 1 after USR1: status $rc (the sim may have finished first)"
  show "$T/b-task1.log"
fi
# the analyzer counts the interrupted run as ended: once task 0 is done it exits, and the
# services job keeps the collector up for the resumed run (should a later analyzer wait
# for interrupted runs, it simply goes on waiting)
finish "$t0" 60
((rc == 0)) && ok "task 0: finished" || { bad "task 0: status $rc"; show "$T/b-task0.log"; }
if until_ok 20 grep -q 'the analyzer exited' "$T/b-services.log"; then
  ok "the analyzer exited with run R4 interrupted (it counted it as ended); the services job goes on"
else
  ok "the analyzer waits for the interrupted run R4"
fi
job "$sweep_id" "$T/b-task1-again.log" SLURM_ARRAY_TASK_ID=1
finish "$last" 90
if ((rc == 0)) && grep -q 'resuming run tiny-R4' "$T/b-task1-again.log" && grep -q 'restarted from' "$B/logs/tiny-R4.log"; then
  ok "task 1 started again: resumed from its checkpoint and finished"
else
  bad "task 1 again: status $rc"
  show "$T/b-task1-again.log"
  show "$B/logs/tiny-R4.log"
fi
finish "$services" 60
if ((rc == 0)); then
  grep -q 'the report again from the recording' "$T/b-services.log" &&
    ok "services: waited for the resumed run, then made the report again from the recording" ||
    ok "services: the analyzer saw the resumed run to its end"
else
  bad "services (B): status $rc"
  show "$T/b-services.log" 30
fi
grep -q 'announced again' "$B/logs/collect.log" || bad "the collector did not see the resumed run"
if [[ -s $B/report.json ]] && runs=$(json_runs "$B/report.json"); then
  n3=$(awk '$1 == "tiny-R3" {print $2}' <<<"$runs") n4=$(awk '$1 == "tiny-R4" {print $2}' <<<"$runs")
  if [[ $(wc -l <<<"$runs") == 2 && -n $n3 && $n3 == "$n4" && $(grep -c ' true$' <<<"$runs") == 2 ]]; then
    ok "report.json: 2 runs; the resumed one has all its snapshots ($n4, as the other)"
  else
    bad "report.json (B) runs: $runs"
  fi
else
  bad "no report.json in $B"
fi
[[ -s $B/recording.h5 ]] || bad "no recording.h5 in $B"

printf '\n%s in %d s\n' "$( ((failures == 0)) && echo "all deploy checks passed" || echo "$failures deploy check(s) FAILED")" \
  $((SECONDS - t_start))
((failures == 0))

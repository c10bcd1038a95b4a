#!/bin/bash
# siloflow services job: the collector and the analyzer of one study, on one node.
#
# The collector binds TCP beyond this node with CURVE keys; once it listens, this job
# writes STUDY_DIR/endpoints.env (host, endpoints, server key) for the sweep's sims to
# read. The analyzer runs next to it (--exit-after-runs N --stop-converged) and writes
# STUDY_DIR/report.json; the recording is STUDY_DIR/recording.h5. The job ends when the
# analyzer has seen every run end and every sweep task has finished. See docs/deploy.md.
#
# Submit with deploy/slurm/submit.sh, or by hand (outside Slurm too: `bash THIS`).
# Every setting is an environment variable with a default:
#   SILOFLOW_BIN           siloflow binary                          [siloflow on PATH]
#   SILOFLOW_STUDY_DIR     study directory, shared with the sim nodes  [$PWD/siloflow-study]
#   SILOFLOW_STUDY_NAME    run ids are NAME-R<R>                     [study]
#   SILOFLOW_RADII         aperture radii in d, space or comma separated  [4 5 6 7 8]
#   SILOFLOW_RADII_FILE    or a file with one radius per line (# comments); wins if set
#   SILOFLOW_PORT          ingest port; fields on PORT+1, requests on PORT+2  [5870]
#   SILOFLOW_BIND_HOST     address the collector binds                [0.0.0.0]
#   SILOFLOW_CONNECT_HOST  host name the sims connect to              [$(hostname)]
#   SILOFLOW_ANALYZER_HOST where the analyzer reaches the collector  [127.0.0.1, or BIND_HOST]
#   SILOFLOW_KEY_DIR       holds collector.key / collector.pub       [STUDY_DIR/keys]
#   SILOFLOW_CURVE_CLIENTS directory of allowed client *.pub (allow-list); empty = any key holder  []
#   SILOFLOW_ANALYZER_KEY  the analyzer's key pair, needed with an allow-list  []
#   SILOFLOW_STOP_CONVERGED 1: the analyzer stops converged sims     [1]
#   SILOFLOW_COLLECT_SET   extra collector keys, "key=value key=value"  []
#   SILOFLOW_ANALYZE_SET   extra analyzer keys, "key=value ..."      []
#   SILOFLOW_FINISH_GRACE  seconds to wait for the sweep's markers after the analyzer exits  [60]
#   SILOFLOW_STATUS_SECONDS seconds between status lines             [60]
#
#SBATCH --job-name=siloflow-services
#SBATCH --nodes=1
#SBATCH --ntasks=1
#SBATCH --cpus-per-task=2
#SBATCH --time=1-00:00:00
set -uo pipefail

BIN=${SILOFLOW_BIN:-siloflow}
STUDY_DIR=${SILOFLOW_STUDY_DIR:-$PWD/siloflow-study}
NAME=${SILOFLOW_STUDY_NAME:-study}
PORT=${SILOFLOW_PORT:-5870}
BIND_HOST=${SILOFLOW_BIND_HOST:-0.0.0.0}
CONNECT_HOST=${SILOFLOW_CONNECT_HOST:-$(hostname)}
KEY_DIR=${SILOFLOW_KEY_DIR:-$STUDY_DIR/keys}
CURVE_CLIENTS=${SILOFLOW_CURVE_CLIENTS:-}
ANALYZER_KEY=${SILOFLOW_ANALYZER_KEY:-}
STOP_CONVERGED=${SILOFLOW_STOP_CONVERGED:-1}
FINISH_GRACE=${SILOFLOW_FINISH_GRACE:-60}
STATUS_SECONDS=${SILOFLOW_STATUS_SECONDS:-60}
case $BIND_HOST in
  0.0.0.0 | '*' | 127.*) ANALYZER_HOST=${SILOFLOW_ANALYZER_HOST:-127.0.0.1} ;;
  *) ANALYZER_HOST=${SILOFLOW_ANALYZER_HOST:-$BIND_HOST} ;;
esac

say() { printf '[%(%H:%M:%S)T] services: %s\n' -1 "$*"; }
die() { say "error: $*" >&2; exit 1; }

# the radii: SILOFLOW_RADII_FILE (one a line) or SILOFLOW_RADII
if [[ -n ${SILOFLOW_RADII_FILE:-} ]]; then
  [[ -r $SILOFLOW_RADII_FILE ]] || die "SILOFLOW_RADII_FILE=$SILOFLOW_RADII_FILE: cannot read it"
  mapfile -t RADII < <(sed -e 's/#.*//' -e 's/[[:space:],]\+/\n/g' "$SILOFLOW_RADII_FILE" | grep -v '^$')
else
  radii=${SILOFLOW_RADII:-4 5 6 7 8}
  read -ra RADII <<<"${radii//,/ }"
fi
N=${#RADII[@]}
((N > 0)) || die "no radii (SILOFLOW_RADII or SILOFLOW_RADII_FILE)"
read -ra COLLECT_SET <<<"${SILOFLOW_COLLECT_SET:-}"
read -ra ANALYZE_SET <<<"${SILOFLOW_ANALYZE_SET:-}"

command -v "$BIN" >/dev/null || die "SILOFLOW_BIN=$BIN: not found"
[[ -r $KEY_DIR/collector.key && -r $KEY_DIR/collector.pub ]] ||
  die "no $KEY_DIR/collector.key / .pub: run \`$BIN keygen --out $KEY_DIR/collector\` (submit.sh does)"
mkdir -p "$STUDY_DIR/logs" "$STUDY_DIR/runs" || die "cannot create $STUDY_DIR"
ENDPOINTS=$STUDY_DIR/endpoints.env
REC=$STUDY_DIR/recording.h5
COL_LOG=$STUDY_DIR/logs/collect.log
AN_LOG=$STUDY_DIR/logs/analyze.log
LISTEN=tcp://$BIND_HOST:$PORT FIELDS=tcp://$BIND_HOST:$((PORT + 1)) REQUESTS=tcp://$BIND_HOST:$((PORT + 2))

col_pid='' an_pid=''
alive() { [[ -n $1 ]] && kill -0 "$1" 2>/dev/null; }
stop() {  # stop PID: SIGINT (clean stop: report written, recording flushed), SIGKILL after $2 s
  local pid=$1 t=$2
  alive "$pid" || return 0
  kill -INT "$pid" 2>/dev/null
  while alive "$pid" && ((t-- > 0)); do sleep 1; done
  alive "$pid" && { say "pid $pid did not stop; killing it"; kill -KILL "$pid" 2>/dev/null; }
  wait "$pid" 2>/dev/null
}
cleanup() {
  rm -f "$ENDPOINTS"
  stop "$an_pid" 300
  stop "$col_pid" 60
}
trap cleanup EXIT
# Slurm: scancel / time limit (TERM), --signal=B:USR1@T, Ctrl-C outside Slurm. SIGINT is
# forwarded (the services take it as a clean stop); the sims then wait for a collector
# (stream.wait_limit) and their tasks fail: resubmit this job with the same
# SILOFLOW_STUDY_DIR (the collector resumes from its recording) and requeue them.
trap 'say "signalled: stopping the analyzer (report) and the collector"; exit 130' TERM INT USR1

# expected run ids and the sweep's markers (STUDY_DIR/runs/ID.done or ID.failed)
IDS=()
for r in "${RADII[@]}"; do IDS+=("$NAME-R$r"); done
count_finished() {
  local n=0 id
  for id in "${IDS[@]}"; do [[ -e $STUDY_DIR/runs/$id.done || -e $STUDY_DIR/runs/$id.failed ]] && ((n++)); done
  echo "$n"
}
pending() {
  local id out=()
  for id in "${IDS[@]}"; do [[ -e $STUDY_DIR/runs/$id.done || -e $STUDY_DIR/runs/$id.failed ]] || out+=("$id"); done
  echo "${out[*]}"
}

# 1. the collector (it resumes from the recording when there is one)
ccargs=(collect --curve-key "$KEY_DIR/collector.key" --listen "$LISTEN" --fields "$FIELDS" --requests "$REQUESTS"
  --record "$REC")
[[ -n $CURVE_CLIENTS ]] && ccargs+=(--curve-clients "$CURVE_CLIENTS")
for kv in "${COLLECT_SET[@]}"; do ccargs+=(--set "$kv"); done
say "study $NAME: $N runs (R = ${RADII[*]} d) in $STUDY_DIR; job ${SLURM_JOB_ID:-(not under Slurm)} on $(hostname)"
[[ -e $REC ]] && say "a recording is there: the collector continues it"
say "$BIN ${ccargs[*]}"
"$BIN" "${ccargs[@]}" >>"$COL_LOG" 2>&1 &
col_pid=$!
# ready once it has bound its sockets (it logs "collector: snapshots on ...")
start_line=$(($(wc -l <"$COL_LOG") + 1))
for ((i = 0; i < 300; i++)); do
  tail -n +"$start_line" "$COL_LOG" | grep -q 'collector: snapshots on' && break
  alive "$col_pid" || { tail -n 5 "$COL_LOG" >&2; die "the collector exited; see $COL_LOG"; }
  sleep 0.1
done
tail -n +"$start_line" "$COL_LOG" | grep -q 'collector: snapshots on' || die "the collector did not start in 30 s; see $COL_LOG"

# 2. where the sims find it (written atomically; removed when this job ends)
cat >"$ENDPOINTS.tmp" <<EOF
# written by siloflow-services.sbatch: the collector of study $NAME (removed when it stops)
SILOFLOW_COLLECTOR_HOST=$CONNECT_HOST
SILOFLOW_LISTEN=tcp://$CONNECT_HOST:$PORT
SILOFLOW_FIELDS=tcp://$CONNECT_HOST:$((PORT + 1))
SILOFLOW_REQUESTS=tcp://$CONNECT_HOST:$((PORT + 2))
SILOFLOW_SERVER_KEY=$KEY_DIR/collector.pub
SILOFLOW_SERVICES_JOB=${SLURM_JOB_ID:-pid$$}
EOF
mv -f "$ENDPOINTS.tmp" "$ENDPOINTS"
say "collector listening (sims connect to tcp://$CONNECT_HOST:$PORT); wrote $ENDPOINTS"

# 3. the analyzer, on this node
abase=(analyze --fields "tcp://$ANALYZER_HOST:$((PORT + 1))" --requests "tcp://$ANALYZER_HOST:$((PORT + 2))"
  --server-key "$KEY_DIR/collector.pub" --out "$STUDY_DIR")
[[ -n $ANALYZER_KEY ]] && abase+=(--client-key "$ANALYZER_KEY")
[[ $STOP_CONVERGED == 1 ]] && abase+=(--stop-converged --control-key "$REC.control-key")
for kv in "${ANALYZE_SET[@]}"; do abase+=(--set "$kv"); done
aargs=("${abase[@]}" --exit-after-runs "$N")
say "$BIN ${aargs[*]}"
"$BIN" "${aargs[@]}" >>"$AN_LOG" 2>&1 &
an_pid=$!

# 4. wait for the analyzer: it exits once N runs have ended. Should every sweep task have
# finished (a marker each) while it waits, a run never reached it (a failed task): give it
# FINISH_GRACE s, then stop it (it writes the report).
last_status=$SECONDS finished_at=''
while alive "$an_pid"; do
  sleep 1
  alive "$col_pid" || die "the collector exited; see $COL_LOG"
  if (($(count_finished) == N)); then
    finished_at=${finished_at:-$SECONDS}
    if ((SECONDS - finished_at >= FINISH_GRACE)); then
      say "every sweep task has finished but the analyzer still waits (a run failed?): stopping it"
      stop "$an_pid" 300
    fi
  fi
  if ((SECONDS - last_status >= STATUS_SECONDS)); then
    last_status=$SECONDS
    say "$(count_finished)/$N sweep tasks finished; waiting for: $(pending)"
  fi
done
wait "$an_pid" 2>/dev/null
an_rc=$?
((an_rc == 127)) && an_rc='stopped by this job'
say "the analyzer exited (status $an_rc); see $AN_LOG"
an_pid=''

# 5. A sim stopped by a signal (time limit, preemption) reports its run as ended, and the
# analyzer counts it: it may have exited before a requeued task resumed its run. Then keep
# the collector up until every sweep task has its marker (an analyzer follows meanwhile,
# for --stop-converged and the live report), and make the report again from the recording.
for ((t = 0; t < FINISH_GRACE && $(count_finished) < N; t++)); do sleep 1; done
why=()
(($(count_finished) < N)) && why+=("sweep tasks still to finish: $(pending)")
tail -n +"$start_line" "$COL_LOG" | grep -q 'ended (interrupted)' &&
  why+=("runs were interrupted (a sim stopped by a signal reports its run as ended, and the analyzer counts it)")
if ((${#why[@]})); then
  say "$(IFS=';' && echo "${why[*]}"); the collector stays up until every task has finished"
  "$BIN" "${abase[@]}" --exit-after-runs 0 --no-plots >>"$AN_LOG" 2>&1 &
  an_pid=$!
  last_status=$SECONDS
  while (($(count_finished) < N)); do
    alive "$col_pid" || die "the collector exited; see $COL_LOG"
    sleep 2
    if ((SECONDS - last_status >= STATUS_SECONDS)); then
      last_status=$SECONDS
      say "$(count_finished)/$N sweep tasks finished; waiting for: $(pending)"
    fi
  done
  sleep 2  # the last field update
  stop "$an_pid" 300
  an_pid=''
  rm -f "$ENDPOINTS"
  stop "$col_pid" 60
  col_pid=''
  fargs=(analyze --from "$REC" --out "$STUDY_DIR" --set analyze.stored_fields=true)
  for kv in "${ANALYZE_SET[@]}"; do fargs+=(--set "$kv"); done
  say "the report again from the recording: $BIN ${fargs[*]}"
  "$BIN" "${fargs[@]}" >>"$AN_LOG" 2>&1 || die "analyze --from failed; see $AN_LOG"
fi
rm -f "$ENDPOINTS"
stop "$col_pid" 60
col_pid=''
failed=()
for id in "${IDS[@]}"; do [[ -e $STUDY_DIR/runs/$id.done ]] || failed+=("$id"); done
say "done: report $STUDY_DIR/report.json, recording $REC${failed[*]:+; not finished: ${failed[*]}}"
((${#failed[@]} == 0))

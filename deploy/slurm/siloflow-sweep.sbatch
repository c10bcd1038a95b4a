#!/bin/bash
# siloflow sweep: an array job, one task per aperture radius; task i runs radius i.
#
# Each task waits for STUDY_DIR/endpoints.env (written by siloflow-services.sbatch once
# its collector listens), then runs one sim streaming to that collector over TCP with
# CURVE, as run NAME-R<R>. The sim checkpoints to STUDY_DIR/checkpoints/NAME-R<R>.h5
# every SILOFLOW_CHECKPOINT_EVERY steps; a task started again (requeued) with that
# checkpoint there continues the run from it. Before the time limit (--signal=B:USR1@T)
# the task stops its sim, which writes a final checkpoint, and requeues itself.
# A finished run leaves STUDY_DIR/runs/NAME-R<R>.done (a requeued finished task does
# nothing); a failed one NAME-R<R>.failed. Log: STUDY_DIR/logs/NAME-R<R>.log.
#
# Outside Slurm: SILOFLOW_TASK=i (or SLURM_ARRAY_TASK_ID=i) bash THIS.
# Exit status: 0 run finished (or already), 1 bad setting, 2 the sim failed, 3 the sim
# could not stream (no collector, or a refused key), 75 interrupted (run it again to resume).
# Every setting is an environment variable with a default:
#   SILOFLOW_BIN            siloflow binary                           [siloflow on PATH]
#   SILOFLOW_STUDY_DIR      study directory (shared)                  [$PWD/siloflow-study]
#   SILOFLOW_STUDY_NAME     run ids are NAME-R<R>                      [study]
#   SILOFLOW_RADII          aperture radii in d, space or comma separated  [4 5 6 7 8]
#   SILOFLOW_RADII_FILE     or a file with one radius per line (# comments); wins if set
#   SILOFLOW_TASK           which radius (0-based)                    [$SLURM_ARRAY_TASK_ID]
#   SILOFLOW_PRESET         sim preset                                 [quick-2d]
#   SILOFLOW_SIM_CONFIG     sim TOML file instead of the preset        []
#   SILOFLOW_DISCHARGE_TIME run.discharge_time [s]; empty = the preset's or config's  []
#   SILOFLOW_THREADS        run.threads (keep it when resuming)        [$SLURM_CPUS_PER_TASK or 1]
#   SILOFLOW_SIM_SET        extra sim keys, "key=value key=value"       []
#   SILOFLOW_CHECKPOINT_EVERY io.checkpoint_every [steps]             [100000]
#   SILOFLOW_CLIENT_KEY     this sim's key pair, for a collector with an allow-list  []
#   SILOFLOW_CONNECT_TIMEOUT stream.connect_timeout [s]               [60]
#   SILOFLOW_WAIT_LIMIT     stream.wait_limit [s]: wait this long for a collector that went away  [600]
#   SILOFLOW_ENDPOINTS_WAIT seconds to wait for endpoints.env          [1800]
#   SILOFLOW_REQUEUE        1: requeue this task when stopped before the time limit  [1]
#   SILOFLOW_POLL_SECONDS   how often the sim's log is checked          [2]
#
#SBATCH --job-name=siloflow-sweep
#SBATCH --nodes=1
#SBATCH --ntasks=1
#SBATCH --cpus-per-task=1
#SBATCH --time=04:00:00
#SBATCH --requeue
#SBATCH --open-mode=append
#SBATCH --signal=B:USR1@120
set -uo pipefail

BIN=${SILOFLOW_BIN:-siloflow}
STUDY_DIR=${SILOFLOW_STUDY_DIR:-$PWD/siloflow-study}
NAME=${SILOFLOW_STUDY_NAME:-study}
TASK=${SILOFLOW_TASK:-${SLURM_ARRAY_TASK_ID:-}}
PRESET=${SILOFLOW_PRESET:-quick-2d}
SIM_CONFIG=${SILOFLOW_SIM_CONFIG:-}
DISCHARGE_TIME=${SILOFLOW_DISCHARGE_TIME:-}
THREADS=${SILOFLOW_THREADS:-${SLURM_CPUS_PER_TASK:-1}}
CHECKPOINT_EVERY=${SILOFLOW_CHECKPOINT_EVERY:-100000}
CLIENT_KEY=${SILOFLOW_CLIENT_KEY:-}
CONNECT_TIMEOUT=${SILOFLOW_CONNECT_TIMEOUT:-60}
WAIT_LIMIT=${SILOFLOW_WAIT_LIMIT:-600}
ENDPOINTS_WAIT=${SILOFLOW_ENDPOINTS_WAIT:-1800}
REQUEUE=${SILOFLOW_REQUEUE:-1}
POLL=${SILOFLOW_POLL_SECONDS:-2}

say() { printf '[%(%H:%M:%S)T] sweep task %s: %s\n' -1 "${TASK:-?}" "$*"; }
die() { say "error: $1" >&2; exit "${2:-1}"; }

if [[ -n ${SILOFLOW_RADII_FILE:-} ]]; then
  [[ -r $SILOFLOW_RADII_FILE ]] || die "SILOFLOW_RADII_FILE=$SILOFLOW_RADII_FILE: cannot read it"
  mapfile -t RADII < <(sed -e 's/#.*//' -e 's/[[:space:],]\+/\n/g' "$SILOFLOW_RADII_FILE" | grep -v '^$')
else
  radii=${SILOFLOW_RADII:-4 5 6 7 8}
  read -ra RADII <<<"${radii//,/ }"
fi
read -ra SIM_SET <<<"${SILOFLOW_SIM_SET:-}"
[[ $TASK =~ ^[0-9]+$ ]] || die "no task index: set SLURM_ARRAY_TASK_ID or SILOFLOW_TASK (0 to $((${#RADII[@]} - 1)))"
((TASK < ${#RADII[@]})) || die "task $TASK: only ${#RADII[@]} radii (${RADII[*]})"
R=${RADII[TASK]}
ID=$NAME-R$R
command -v "$BIN" >/dev/null || die "SILOFLOW_BIN=$BIN: not found"
[[ -z $SIM_CONFIG || -r $SIM_CONFIG ]] || die "SILOFLOW_SIM_CONFIG=$SIM_CONFIG: cannot read it"
mkdir -p "$STUDY_DIR/logs" "$STUDY_DIR/runs" "$STUDY_DIR/checkpoints" || die "cannot create $STUDY_DIR"
DONE=$STUDY_DIR/runs/$ID.done FAILED=$STUDY_DIR/runs/$ID.failed
CHECKPOINT=$STUDY_DIR/checkpoints/$ID.h5
LOG=$STUDY_DIR/logs/$ID.log
if [[ -e $DONE ]]; then
  say "run $ID has finished already ($DONE); nothing to do"
  exit 0
fi
rm -f "$FAILED"

# the collector's endpoints, from the services job
ENDPOINTS=$STUDY_DIR/endpoints.env
t0=$SECONDS
[[ -e $ENDPOINTS ]] || say "waiting for $ENDPOINTS (the services job writes it once its collector listens)"
while [[ ! -e $ENDPOINTS ]]; do
  ((SECONDS - t0 >= ENDPOINTS_WAIT)) && die "no $ENDPOINTS after $ENDPOINTS_WAIT s: is the services job running?"
  sleep 1
done
EP_LISTEN='' EP_KEY='' EP_JOB=''
while IFS='=' read -r k v; do
  case $k in
    SILOFLOW_LISTEN) EP_LISTEN=$v ;;
    SILOFLOW_SERVER_KEY) EP_KEY=$v ;;
    SILOFLOW_SERVICES_JOB) EP_JOB=$v ;;
  esac
done <"$ENDPOINTS"
[[ -n $EP_LISTEN && -n $EP_KEY ]] || die "$ENDPOINTS names no SILOFLOW_LISTEN / SILOFLOW_SERVER_KEY"

args=(sim)
if [[ -n $SIM_CONFIG ]]; then args+=(--config "$SIM_CONFIG"); else args+=(--preset "$PRESET"); fi
for kv in "${SIM_SET[@]}"; do args+=(--set "$kv"); done
[[ -n $DISCHARGE_TIME ]] && args+=(--set "run.discharge_time=$DISCHARGE_TIME")
args+=(--set "geometry.aperture_radius_d=$R" --set "run.threads=$THREADS"
  --set "stream.endpoint=$EP_LISTEN" --set "stream.server_key=$EP_KEY" --set "stream.run_id=$ID"
  --set "stream.connect_timeout=$CONNECT_TIMEOUT" --set "stream.wait_limit=$WAIT_LIMIT"
  --set "io.checkpoint_file=$CHECKPOINT" --set "io.checkpoint_every=$CHECKPOINT_EVERY")
[[ -n $CLIENT_KEY ]] && args+=(--set "stream.client_key=$CLIENT_KEY")
if [[ -e $CHECKPOINT ]]; then
  args+=(--set "io.restart_file=$CHECKPOINT")
  say "resuming run $ID from $CHECKPOINT"
fi

say "run $ID (R = $R d) to $EP_LISTEN (services job $EP_JOB), job ${SLURM_JOB_ID:-(not under Slurm)} on $(hostname); log $LOG"
say "$BIN ${args[*]}"
touch "$LOG"
from=$(($(stat -c %s "$LOG") + 1))  # this attempt's part of the log
printf '=== %s: job %s on %s\n' "$(date '+%F %T')" "${SLURM_JOB_ID:-none}" "$(hostname)" >>"$LOG"
# SIGINT stops the sim cleanly (final checkpoint, run end). SIGINT, not TERM: Slurm may
# TERM the sim itself, and a second signal of the same kind kills it at once.
stopping='' requeue=0 trapped='' sim_pid=''
stop_sim() { [[ -n $sim_pid ]] && kill -INT "$sim_pid" 2>/dev/null; }
trap 'say "time limit near: stopping the sim (it writes its checkpoint)"; trapped=1 stopping=usr1 requeue=$REQUEUE; stop_sim' USR1
trap 'say "signalled: stopping the sim (it writes its checkpoint)"; trapped=1 stopping=term; stop_sim' TERM INT
"$BIN" "${args[@]}" >>"$LOG" 2>&1 &
sim_pid=$!
[[ -n $stopping ]] && stop_sim  # signalled while it was being started
nostream=''
while kill -0 "$sim_pid" 2>/dev/null; do
  sleep "$POLL"
  # streaming is what this task is for: a sim that cannot stream is stopped, not left running alone
  if [[ -z $nostream ]] && tail -c +"$from" "$LOG" | grep -q -e 'running without streaming' -e 'streaming stops'; then
    nostream=1
    say "the sim cannot stream to $EP_LISTEN (see $LOG): stopping it"
    kill -INT "$sim_pid" 2>/dev/null
  fi
done
while :; do  # the sim's exit status (a trap that runs during `wait` ends it early: wait again)
  trapped=''
  wait "$sim_pid"
  rc=$?
  [[ -n $trapped ]] || break
done
tail -c +"$from" "$LOG" | grep -q -e 'running without streaming' -e 'streaming stops' && nostream=1
stamp="$(date '+%F %T') job ${SLURM_JOB_ID:-none} on $(hostname), sim exit status $rc"
if [[ -n $nostream ]]; then
  echo "$stamp; could not stream" >"$FAILED"
  tail -n 3 "$LOG" >&2
  die "run $ID did not stream to the collector at $EP_LISTEN (a wrong or refused key, or no collector); its checkpoint is kept" 3
fi
case $rc in
  0)
    echo "$stamp" >"$DONE"
    say "run $ID finished"
    exit 0
    ;;
  130)
    if [[ $requeue == 1 && -n ${SLURM_JOB_ID:-} ]] && command -v scontrol >/dev/null; then
      say "run $ID interrupted; requeueing job $SLURM_JOB_ID (it resumes from $CHECKPOINT)"
      scontrol requeue "$SLURM_JOB_ID" || say "scontrol requeue failed: requeue it by hand"
    else
      say "run $ID interrupted (${stopping:-by a signal to the sim}); start this task again to resume from $CHECKPOINT"
    fi
    exit 75
    ;;
  *)
    echo "$stamp" >"$FAILED"
    tail -n 5 "$LOG" >&2
    die "run $ID: the sim failed (exit status $rc); see $LOG" 2
    ;;
esac

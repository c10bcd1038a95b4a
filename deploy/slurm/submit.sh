#!/bin/bash
# Submit a siloflow study to Slurm: makes the CURVE keys if missing, submits the services
# job (collector + analyzer, siloflow-services.sbatch), then the sweep (one array task
# per radius, siloflow-sweep.sbatch) with --dependency=after:SERVICES, and prints what it
# did. See docs/deploy.md.
#
#   SILOFLOW_STUDY_DIR=/shared/me/study1 SILOFLOW_RADII="4 5 6 7 8" deploy/slurm/submit.sh
#
# Settings (environment variables; the jobs get them all, with paths made absolute):
#   SILOFLOW_BIN            siloflow binary               [build/siloflow of this checkout, else siloflow on PATH]
#   SILOFLOW_STUDY_DIR      study directory, on a file system every node sees  [$PWD/siloflow-study]
#   SILOFLOW_STUDY_NAME     run ids are NAME-R<R>         [study]
#   SILOFLOW_RADII          aperture radii in d           [4 5 6 7 8]
#   SILOFLOW_RADII_FILE     or a file, one radius a line (wins if set)
#   SILOFLOW_PRESET / SILOFLOW_SIM_CONFIG / SILOFLOW_DISCHARGE_TIME / SILOFLOW_SIM_SET
#                           what each sim runs (siloflow-sweep.sbatch)  [quick-2d]
#   SILOFLOW_PORT           collector ports PORT, PORT+1, PORT+2  [5870]
#   SILOFLOW_KEY_DIR        where the keys are made      [STUDY_DIR/keys]
#   SILOFLOW_ALLOWLIST      1: also make sim and analyzer key pairs and admit only them
#                           (KEY_DIR/clients/*.pub, --curve-clients)  [0]
#   SILOFLOW_TIME_SERVICES  --time of the services job (give it the whole sweep)  [1-00:00:00]
#   SILOFLOW_TIME_SIM       --time of each sweep task     [04:00:00]
#   SILOFLOW_CPUS_PER_SIM   --cpus-per-task of each task (= run.threads)  [1]
#   SILOFLOW_MAX_PARALLEL   at most this many tasks at once (--array=...%N); empty = no limit  []
#   SILOFLOW_REQUEUE_MARGIN seconds before a task's time limit when it checkpoints and requeues  [120]
#   SILOFLOW_PARTITION, SILOFLOW_ACCOUNT  --partition, --account of both jobs  []
#   SILOFLOW_SBATCH_ARGS    more sbatch options for both jobs, e.g. "--qos=long"  []
#   SILOFLOW_SBATCH         the sbatch program (tests/deploy uses a stand-in)  [sbatch]
# The other SILOFLOW_* of the two job scripts (documented at their tops) pass through.
set -euo pipefail

here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
say() { printf 'submit: %s\n' "$*"; }
die() { printf 'submit: error: %s\n' "$*" >&2; exit 1; }
abspath() { [[ $1 == /* ]] && echo "$1" || echo "$PWD/$1"; }

if [[ -z ${SILOFLOW_BIN:-} ]]; then
  if [[ -x $here/../../build/siloflow ]]; then SILOFLOW_BIN=$(cd "$here/../../build" && pwd)/siloflow
  else SILOFLOW_BIN=$(command -v siloflow) || die "no siloflow binary: set SILOFLOW_BIN"; fi
fi
[[ $SILOFLOW_BIN == */* ]] && SILOFLOW_BIN=$(abspath "$SILOFLOW_BIN")
[[ -x $SILOFLOW_BIN ]] || die "SILOFLOW_BIN=$SILOFLOW_BIN: not executable"
SILOFLOW_STUDY_DIR=$(abspath "${SILOFLOW_STUDY_DIR:-$PWD/siloflow-study}")
SILOFLOW_KEY_DIR=$(abspath "${SILOFLOW_KEY_DIR:-$SILOFLOW_STUDY_DIR/keys}")
[[ -n ${SILOFLOW_SIM_CONFIG:-} ]] && SILOFLOW_SIM_CONFIG=$(abspath "$SILOFLOW_SIM_CONFIG")
SBATCH=${SILOFLOW_SBATCH:-sbatch}
command -v "$SBATCH" >/dev/null || die "no $SBATCH here: run this on a Slurm login node"

# the radii, as one list both jobs see (the file is read once, here)
if [[ -n ${SILOFLOW_RADII_FILE:-} ]]; then
  [[ -r $SILOFLOW_RADII_FILE ]] || die "SILOFLOW_RADII_FILE=$SILOFLOW_RADII_FILE: cannot read it"
  mapfile -t radii < <(sed -e 's/#.*//' -e 's/[[:space:],]\+/\n/g' "$SILOFLOW_RADII_FILE" | grep -v '^$')
  unset SILOFLOW_RADII_FILE
else
  r=${SILOFLOW_RADII:-4 5 6 7 8}
  read -ra radii <<<"${r//,/ }"
fi
n=${#radii[@]}
((n > 0)) || die "no radii"
for i in "${!radii[@]}"; do  # as `siloflow study` names them: 4.0 -> 4 (run id study-R4)
  [[ ${radii[i]} =~ ^[0-9]*\.?[0-9]+$ ]] || die "radius '${radii[i]}' is not a positive number"
  radii[i]=$(LC_ALL=C printf '%g' "${radii[i]}")
done
SILOFLOW_RADII="${radii[*]}"

mkdir -p "$SILOFLOW_STUDY_DIR/logs" "$SILOFLOW_KEY_DIR"
chmod 700 "$SILOFLOW_KEY_DIR"
keygen() {  # keygen NAME: KEY_DIR/NAME.key and .pub, unless they exist
  if [[ -e $SILOFLOW_KEY_DIR/$1.key && -e $SILOFLOW_KEY_DIR/$1.pub ]]; then
    say "keys: $SILOFLOW_KEY_DIR/$1.key exists, kept"
  else
    local msg
    msg=$("$SILOFLOW_BIN" keygen --out "$SILOFLOW_KEY_DIR/$1" 2>&1) || die "siloflow keygen --out $SILOFLOW_KEY_DIR/$1: $msg"
    say "keys: made $SILOFLOW_KEY_DIR/$1.key (secret) and $1.pub"
  fi
}
keygen collector
if [[ ${SILOFLOW_ALLOWLIST:-0} == 1 ]]; then
  keygen sim
  keygen analyzer
  mkdir -p "$SILOFLOW_KEY_DIR/clients"
  cp "$SILOFLOW_KEY_DIR/sim.pub" "$SILOFLOW_KEY_DIR/analyzer.pub" "$SILOFLOW_KEY_DIR/clients/"
  export SILOFLOW_CURVE_CLIENTS=$SILOFLOW_KEY_DIR/clients SILOFLOW_CLIENT_KEY=$SILOFLOW_KEY_DIR/sim.key \
    SILOFLOW_ANALYZER_KEY=$SILOFLOW_KEY_DIR/analyzer.key
  say "allow-list: the collector admits only $SILOFLOW_KEY_DIR/clients/*.pub"
fi
[[ -e $SILOFLOW_STUDY_DIR/recording.h5 ]] && say "note: $SILOFLOW_STUDY_DIR/recording.h5 exists; the collector continues it"
rm -f "$SILOFLOW_STUDY_DIR/endpoints.env"  # left by a services job that was killed
# every task is submitted again: the failed ones are to be run again (finished ones are skipped)
if compgen -G "$SILOFLOW_STUDY_DIR/runs/*.failed" >/dev/null; then
  say "removing the markers of failed runs: $(cd "$SILOFLOW_STUDY_DIR/runs" && echo *.failed)"
  rm -f "$SILOFLOW_STUDY_DIR"/runs/*.failed
fi
export SILOFLOW_BIN SILOFLOW_STUDY_DIR SILOFLOW_KEY_DIR SILOFLOW_RADII
[[ -n ${SILOFLOW_SIM_CONFIG:-} ]] && export SILOFLOW_SIM_CONFIG

common=(--parsable --export=ALL)
[[ -n ${SILOFLOW_PARTITION:-} ]] && common+=(--partition="$SILOFLOW_PARTITION")
[[ -n ${SILOFLOW_ACCOUNT:-} ]] && common+=(--account="$SILOFLOW_ACCOUNT")
read -ra extra <<<"${SILOFLOW_SBATCH_ARGS:-}"
common+=("${extra[@]}")
name=${SILOFLOW_STUDY_NAME:-study}
logs=$SILOFLOW_STUDY_DIR/logs

services=("$SBATCH" "${common[@]}" --job-name="siloflow-$name-services" --time="${SILOFLOW_TIME_SERVICES:-1-00:00:00}"
  --output="$logs/slurm-services-%j.out" "$here/siloflow-services.sbatch")
say "${services[*]}"
out=$("${services[@]}") || die "sbatch of the services job failed"
services_id=${out%%;*}
[[ $services_id =~ ^[0-9]+$ ]] || die "sbatch printed '$out', not a job id"
say "services job $services_id: collector + analyzer; it writes $SILOFLOW_STUDY_DIR/endpoints.env"

array="0-$((n - 1))${SILOFLOW_MAX_PARALLEL:+%$SILOFLOW_MAX_PARALLEL}"
sweep=("$SBATCH" "${common[@]}" --job-name="siloflow-$name-sweep" --array="$array" --dependency="after:$services_id"
  --time="${SILOFLOW_TIME_SIM:-04:00:00}" --cpus-per-task="${SILOFLOW_CPUS_PER_SIM:-1}"
  --signal="B:USR1@${SILOFLOW_REQUEUE_MARGIN:-120}" --output="$logs/slurm-sweep-%A_%a.out"
  "$here/siloflow-sweep.sbatch")
say "${sweep[*]}"
out=$("${sweep[@]}") || die "sbatch of the sweep failed (the services job $services_id is queued: scancel $services_id)"
sweep_id=${out%%;*}
[[ $sweep_id =~ ^[0-9]+$ ]] || die "sbatch printed '$out', not a job id (the services job $services_id is queued)"
say "sweep job ${sweep_id}: $n tasks, R = $SILOFLOW_RADII d (task i runs the i-th)"
cat <<EOF
submit: watch:  squeue -j $services_id,$sweep_id
        tail -f $logs/slurm-services-$services_id.out $logs/analyze.log
        report: $SILOFLOW_STUDY_DIR/report.json, recording: $SILOFLOW_STUDY_DIR/recording.h5
        stop:   scancel $sweep_id $services_id
EOF

#!/bin/bash
# quick-2d with the default snapshot interval (0.01 s), streaming on vs off, back to back
B="$(cd "$(dirname "$0")/.." && pwd)/build/siloflow"
mkdir -p /tmp/sbench && cd /tmp/sbench && rm -f rec2.h5
$B collect --listen ipc:///tmp/sbench/in2 --fields ipc:///tmp/sbench/f2 --requests ipc:///tmp/sbench/r2 --record /tmp/sbench/rec2.h5 --set collect.status_seconds=0 > col2.log 2>&1 &
CP=$!
for rep in 1 2; do
for mode in off on; do
  if [ $mode = on ]; then a="--set stream.endpoint=ipc:///tmp/sbench/in2 --set stream.run_id=cmp-$rep"; else a="--set stream.enabled=false"; fi
  s=$(date +%s.%N)
  OMP_WAIT_POLICY=passive $B sim --preset quick-2d --set run.threads=1 --set run.discharge_time=0.3 --set io.progress_seconds=0 $a > sim-$mode-$rep.log 2>&1
  e=$(date +%s.%N)
  echo "$mode rep$rep wall $(echo "$e - $s" | bc) s; $(grep -o 'streamed.*' sim-$mode-$rep.log)"
done
done
kill $CP; wait

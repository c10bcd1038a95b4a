#!/usr/bin/env bash
# The collector benchmark table of docs/BENCHMARKS.md: grains per second through
# decode, binning (all grains binned / the default region) and recording, one core.
set -euo pipefail
B="$(dirname "$0")/../build/siloflow"
printf "| dim | grains | bins (all / default) | decode | bin, all binned | bin, default region | record | total |\n|---|---|---|---|---|---|---|---|\n"
for cfg in "3 20000 200" "3 200000 40" "2 20000 200" "2 200000 40"; do
  set -- $cfg
  "$B" bench --collector --dim "$1" --particles "$2" --snapshots "$3" | tail -1 | /usr/bin/python3 -c '
import json, sys
j = json.load(sys.stdin)
print("| %d | %d | %d / %d | %.3g | %.3g | %.3g | %.3g | %.3g |" % (j["dim"], j["particles"], j["bins"], j["bins_default_region"],
      j["decode_grains_per_second"], j["bin_grains_per_second"], j["bin_default_region_grains_per_second"],
      j["record_grains_per_second"], j["total_grains_per_second"]))'
done

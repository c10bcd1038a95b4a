#!/bin/bash
# Builds the libFuzzer targets with clang (ASan + UBSan) in build-fuzz/ and runs each
# for SECONDS (default 300) on one core from its seed corpus, printing libFuzzer's
# final line (runs, coverage, corpus). A crash, leak, hang (-timeout=10 s per input) or
# sanitizer report stops the run and leaves the input in build-fuzz/crash-*; the script
# then exits non-zero. The figures in docs/RELIABILITY.md ("Fuzzing") come from it:
#   bash tests/fuzz/run.sh 600
set -euo pipefail
cd "$(dirname "$0")/../.."
seconds=${1:-300}
b=build-fuzz
cmake -S . -B "$b" -DSILOFLOW_FUZZ=ON -DCMAKE_CXX_COMPILER=clang++ -DCMAKE_BUILD_TYPE=RelWithDebInfo > "$b.log" 2>&1 ||
  { tail -20 "$b.log"; exit 1; }
cmake --build "$b" -j2 --target fuzz_decode fuzz_dump fuzz_make_seeds >> "$b.log" 2>&1 || { tail -30 "$b.log"; exit 1; }
mkdir -p "$b/corpus-decode" "$b/corpus-dump"
"$b/tests/fuzz_make_seeds" "$b/corpus-decode" > /dev/null
frame() {  # frame STEP N: a dump frame of N grains falling through z = 0
  printf 'ITEM: TIMESTEP\n%d\nITEM: NUMBER OF ATOMS\n%d\nITEM: BOX BOUNDS ff ff ff\n-0.1 0.1\n-0.1 0.1\n-0.1 0.1\n' "$1" "$2"
  printf 'ITEM: ATOMS id type x y z vx vy vz radius mass\n'
  for ((i = 1; i <= $2; i++)); do printf '%d 1 %g 0 %g 0 0 -0.2 5e-4 1.3e-6\n' "$i" "0.001$i" "0.00$((5 - $1 / 1000))"; done
}
{ frame 1000 3; frame 2000 3; frame 3000 2; } > "$b/corpus-dump/seed0"
{ frame 1000 1; frame 2000 1; } > "$b/corpus-dump/seed1"
status=0
for t in decode dump; do
  echo "fuzz_$t: ${seconds} s"
  (cd "$b" && ./tests/fuzz_$t -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 -max_len=65536 \
    -print_final_stats=1 "corpus-$t" > "fuzz_$t.log" 2>&1) || status=$?
  grep -E "^(Done|stat::number_of_executed_units|stat::peak_rss_mb|#[0-9]+ *DONE)|ERROR|SUMMARY" "$b/fuzz_$t.log" | head -8
  echo "  corpus: $(ls "$b/corpus-$t" | wc -l) inputs"
done
exit $status

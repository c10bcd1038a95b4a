#!/usr/bin/env bash
# The C++ sources follow .clang-format (ctest Format.SourcesFollowClangFormat, CI).
# Lists each file that differs and the command that fixes it; exit 77 (ctest: skipped)
# when clang-format is not installed (scripts/setup.sh --tests installs it).
set -euo pipefail
cd "$(dirname "$0")/.."
cf=$(command -v clang-format || command -v clang-format-14 || true)
[ -n "$cf" ] || { echo "check_format: clang-format not installed (apt-get install clang-format); skipped"; exit 77; }
if git rev-parse --is-inside-work-tree >/dev/null 2>&1; then
  mapfile -t files < <(git ls-files '*.cpp' '*.hpp')
else
  mapfile -t files < <(find common proto sim collector analyzer study app tests bench -name '*.cpp' -o -name '*.hpp' 2>/dev/null)
fi
bad=()
for f in "${files[@]}"; do
  [ -f "$f" ] || continue
  "$cf" --dry-run --Werror "$f" >/dev/null 2>&1 || bad+=("$f")
done
if ((${#bad[@]})); then
  echo "check_format: ${#bad[@]} of ${#files[@]} files differ from .clang-format:"
  printf '  %s\n' "${bad[@]}"
  echo "fix: clang-format -i ${bad[*]}"
  exit 1
fi
echo "check_format: ${#files[@]} files follow .clang-format ($("$cf" --version | head -1))"

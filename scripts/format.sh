#!/usr/bin/env bash
# Formats ptinav's sources with the project's configuration (docs/development.md, "Lint and
# format"): ruff for Python (pyproject.toml, [tool.ruff]: the import order, then the layout),
# clang-format for C++ (.clang-format).
#
#   bash scripts/format.sh                  rewrite the project's sources in place
#   bash scripts/format.sh --check          change nothing; run the checks the test suite runs
#                                           (ruff check, ruff format --check, clang-format
#                                           --dry-run -Werror), name every offending file, and
#                                           exit 1 if there is one
#   bash scripts/format.sh [--check] PATH…  the same on these files and folders only
#
#   RUFF, CLANG_FORMAT   the tools to run (default: those of $PTINAV_VENV, else those on PATH)
#   PTINAV_VENV          virtual environment holding them (default: .venv; pip install -e '.[test]')
set -euo pipefail

check=0
if [[ ${1:-} == --check ]]; then
  check=1
  shift
fi
for arg in "$@"; do
  [[ -e $arg ]] || { echo "format.sh: no such file or folder: $arg" >&2; exit 2; }
done

root=$(cd "$(dirname "$0")/.." && pwd)
paths=()
for arg in "$@"; do paths+=("$(realpath "$arg")"); done
cd "$root"
# The project's sources: the Python package, its tests and scripts; the C++ core, its
# headers, tests and benchmarks.
py_default=(python tests scripts)
cpp_default=(cpp include tests/cpp bench)

venv=${PTINAV_VENV:-.venv}
find_tool() {  # find_tool NAME: $venv/bin/NAME, else NAME on PATH
  if [[ -x $venv/bin/$1 ]]; then echo "$venv/bin/$1"; else command -v "$1" || true; fi
}
ruff=${RUFF:-$(find_tool ruff)}
clang_format=${CLANG_FORMAT:-$(find_tool clang-format)}
for t in "ruff:$ruff" "clang-format:$clang_format"; do
  if [[ -z ${t#*:} ]]; then
    echo "format.sh: ${t%%:*} not found; install it with: pip install -e '.[test]'" >&2
    exit 2
  fi
done

# The files: Python ones go to ruff (which finds them in folders itself, skipping what
# .gitignore names), C++ ones to clang-format.
py=()
cpp_dirs=()
cpp=()
if ((${#paths[@]})); then
  for p in "${paths[@]}"; do
    if [[ -d $p ]]; then
      py+=("$p")
      cpp_dirs+=("$p")
    elif [[ $p == *.py ]]; then
      py+=("$p")
    elif [[ $p == *.cpp || $p == *.hpp ]]; then
      cpp+=("$p")
    fi
  done
else
  for d in "${py_default[@]}"; do [[ -d $d ]] && py+=("$d"); done
  for d in "${cpp_default[@]}"; do [[ -d $d ]] && cpp_dirs+=("$d"); done
fi
if ((${#cpp_dirs[@]})); then
  while IFS= read -r -d '' f; do cpp+=("$f"); done < <(
    find "${cpp_dirs[@]}" \( -name build -o -name '.*' -o -name node_modules \) -prune -o \
      -type f \( -name '*.cpp' -o -name '*.hpp' \) -print0 | sort -z)
fi

ruff_args=(--config "$root/pyproject.toml")
style="--style=file:$root/.clang-format"

if ((!check)); then
  if ((${#py[@]})); then
    "$ruff" check "${ruff_args[@]}" --select I --fix --quiet "${py[@]}"
    "$ruff" format "${ruff_args[@]}" --quiet "${py[@]}"
  fi
  if ((${#cpp[@]})); then
    "$clang_format" "$style" -i "${cpp[@]}"
  fi
  exit 0
fi

failed=0
if ((${#py[@]})); then
  if ! out=$("$ruff" check "${ruff_args[@]}" --output-format concise --quiet "${py[@]}" 2>&1); then
    echo "ruff check (fix by hand, or the import order with scripts/format.sh):"
    echo "$out"
    failed=1
  fi
  if ! out=$("$ruff" format "${ruff_args[@]}" --check --output-format concise "${py[@]}" 2>&1); then
    echo "ruff format --check (fix with scripts/format.sh):"
    echo "$out"
    failed=1
  fi
fi
if ((${#cpp[@]})); then
  if ! out=$("$clang_format" "$style" --dry-run -Werror "${cpp[@]}" 2>&1); then
    # One diagnostic per misplaced token: name each file once. Anything else (a bad
    # .clang-format, an unreadable file) is shown as it came.
    offending=$(echo "$out" | sed -n 's/^\(.*\):[0-9]*:[0-9]*: error: code should be clang-formatted.*/\1/p' | sort -u)
    echo "clang-format --dry-run -Werror (fix with scripts/format.sh):"
    if [[ -n $offending ]]; then
      echo "$offending" | sed 's/^/Would reformat: /'
    else
      echo "$out"
    fi
    failed=1
  fi
fi
exit "$failed"

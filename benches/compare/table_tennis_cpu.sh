#!/usr/bin/env bash
# CPU time and instructions (perf stat) of the same fixed workload before and after the
# working tree's changes: the integration test `table_tennis_digest` (4,000 rollouts and
# 400 traces with their digests checked), built from BASE's sources and from the working
# tree's, run alternately ROUNDS times. Task-clock counts only the process's own CPU time,
# so a loaded machine inflates it less than wall time (this machine's perf has no hardware
# counters; `valgrind --tool=callgrind` on the two binaries counts instructions).
# Usage: benches/compare/table_tennis_cpu.sh BASE [ROUNDS, default 5]
set -euo pipefail
cd "$(dirname "$0")/../.."
base=$1 rounds=${2:-5}
out=$(mktemp -d)
build() { # prints the test binary's path
    cargo test -p empowered-tasks --test integration --no-run --message-format=json 2>/dev/null |
        python3 -c 'import json,sys
for l in sys.stdin:
    m = json.loads(l)
    if m.get("reason") == "compiler-artifact" and m["target"]["name"] == "integration" and m.get("executable"):
        print(m["executable"])'
}
stash=$(mktemp -d)
mapfile -t changed < <(git diff --name-only "$base" -- crates/empowered-tasks/src)
for f in "${changed[@]}"; do mkdir -p "$stash/$(dirname "$f")"; cp "$f" "$stash/$f"; done
restore() { for f in "${changed[@]}"; do cp "$stash/$f" "$f"; done; }
trap restore EXIT
for f in "${changed[@]}"; do git show "$base:$f" >"$f"; done
cp "$(build)" "$out/old"
restore
trap - EXIT
cp "$(build)" "$out/new"
for i in $(seq "$rounds"); do
    for v in old new; do
        perf stat -x, -e task-clock -o "$out/$v.$i" \
            "$out/$v" table_tennis_digest --test-threads 1 >/dev/null
        echo "$v round $i load $(cut -d' ' -f1 /proc/loadavg): $(grep task-clock "$out/$v.$i" | cut -d, -f1) ms"
    done
done
echo "binaries (for callgrind): $out/old $out/new"

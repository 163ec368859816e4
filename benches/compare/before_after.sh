#!/usr/bin/env bash
# Criterion medians of one bench before and after the working tree's changes, measured in
# one run so that both see the same machine load: the sources under crates/ that differ
# from BASE are swapped to BASE's versions, built and measured (--save-baseline old), then
# swapped back, built and measured (--save-baseline after: criterion 0.5 keeps its current
# run in a directory called `new`, and saving a baseline of that name truncates its
# estimates). The load average is printed before and after each measurement, and the
# medians at the end.
# Usage: benches/compare/before_after.sh BASE PACKAGE BENCH [criterion filter]
set -euo pipefail
cd "$(dirname "$0")/../.."
base=$1 package=$2 bench=$3 filter=${4:-}
stash=$(mktemp -d)
mapfile -t changed < <(git diff --name-only "$base" -- crates)
mapfile -t added < <(git diff --name-only --diff-filter=A "$base" -- crates)
restore() {
    for f in "${changed[@]}"; do
        mkdir -p "$(dirname "$f")"
        cp "$stash/$f" "$f"
    done
}
for f in "${changed[@]}"; do
    mkdir -p "$stash/$(dirname "$f")"
    cp "$f" "$stash/$f"
done
trap restore EXIT
for f in "${changed[@]}"; do
    if printf '%s\n' "${added[@]}" | grep -qx "$f"; then
        rm "$f" # added since BASE; the old build must not see it
    else
        git show "$base:$f" >"$f"
    fi
done
measure() {
    echo "== $1: $(date -u +%H:%M:%S) load $(cut -d' ' -f1-3 /proc/loadavg)"
    cargo bench -p "$package" --bench "$bench" -- ${filter:+"$filter"} --save-baseline "$1"
    echo "== $1 done: $(date -u +%H:%M:%S) load $(cut -d' ' -f1-3 /proc/loadavg)"
}
measure old
restore
trap - EXIT
measure after
for dir in target/criterion/*/*/after target/criterion/*/after; do
    [ -f "$dir/estimates.json" ] || continue
    bench=$(dirname "$dir")
    [ -f "$bench/old/estimates.json" ] || continue
    python3 - "$bench" <<'PY'
import json, sys
b = sys.argv[1]
m = [json.load(open(f"{b}/{v}/estimates.json"))["median"]["point_estimate"] for v in ("old", "after")]
print(f"{b.removeprefix('target/criterion/')}: median {m[0] / 1e3:.1f} µs → {m[1] / 1e3:.1f} µs, {m[0] / m[1]:.2f}×")
PY
done

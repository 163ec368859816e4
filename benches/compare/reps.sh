#!/usr/bin/env bash
# One run of the criterion REPS update bench and of MushroomRL's REPS core
# (reps_mushroom.py) on the same batch, back to back on one core each, and a Markdown row.
# MushroomRL is installed without its dependencies (torch, OpenCV, pygame: the REPS core
# never calls them) into the venv of run.sh (target/compare-venv).
# Usage: benches/compare/reps.sh [repeats of the MushroomRL update, default 2000]
set -euo pipefail
cd "$(dirname "$0")/../.."
. benches/compare/venv.sh
if ! "$venv/bin/python" -c "import importlib.util, sys; sys.exit(importlib.util.find_spec('mushroom_rl') is None)"; then
    "$venv/bin/pip" install --quiet --no-deps mushroom-rl==1.10.2
fi
# The bench writes target/compare-reps-batch.json before it measures.
cargo bench -p empowered --bench update -- reps_update >target/compare-reps-criterion.log 2>&1
mush=$("$venv/bin/python" benches/compare/reps_mushroom.py target/compare-reps-batch.json "${1:-2000}")
ours=$("$venv/bin/python" -c "import json; print(json.load(open('target/criterion/reps_update_n50_d30/new/estimates.json'))['median']['point_estimate'] * 1e-9)")
"$venv/bin/python" - "$mush" "$ours" <<'PY'
import json, sys
m = json.loads(sys.argv[1]); o = float(sys.argv[2])
print(f"NumPy {m['numpy']}, SciPy {m['scipy']}, mushroom-rl 1.10.2; medians of one run on this machine\n")
print("| REPS update (N = 50, d = 30) | ours (criterion median) | MushroomRL REPS core (median) | ratio |")
print("|---|---|---|---|")
print(f"| same batch | {o * 1e6:.1f} µs | {m['reps_s'] * 1e6:.0f} µs (of {m['repeats']}) | {m['reps_s'] / o:.1f}× |")
PY

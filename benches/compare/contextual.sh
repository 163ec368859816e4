#!/usr/bin/env bash
# One run of the criterion contextual update bench and of the NumPy/SciPy prototype
# (contextual_prototype.py) on the same machine, back to back, and a Markdown table of both.
# The prototype runs in the venv of run.sh (target/compare-venv).
# Usage: benches/compare/contextual.sh [repeats of each prototype Empowered Skills update, default 3]
set -euo pipefail
cd "$(dirname "$0")/../.."
. benches/compare/venv.sh
cargo bench -p empowered --bench contextual >target/compare-contextual-criterion.log 2>&1
"$venv/bin/python" benches/compare/contextual_prototype.py --check
proto=$("$venv/bin/python" benches/compare/contextual_prototype.py "${1:-3}")
"$venv/bin/python" - "$proto" <<'PY'
import json, sys
p = json.loads(sys.argv[1])
def ours(name):
    path = f"target/criterion/{name}/new/estimates.json"
    return json.load(open(path))["median"]["point_estimate"] * 1e-9
def t(s): return f"{s * 1e6:.0f} µs" if s < 1e-3 else (f"{s * 1e3:.3g} ms" if s < 1 else f"{s:.3g} s")
print(f"NumPy {p['numpy']}, SciPy {p['scipy']}; medians of one run on this machine\n")
print("| update (N = 50, d = 30) | ours (criterion median) | NumPy/SciPy prototype (median) | ratio |")
print("|---|---|---|---|")
for dc in (2, 6):
    for kind, bench, label in (("reps", f"contextual_reps_update_c{dc}", "contextual REPS"),
                               ("empowered", f"contextual_empowered_update_c{dc}",
                                "contextual Empowered Skills, k = 20, 32×32 grid")):
        o, q = ours(bench), p[f"{kind}_c{dc}"]
        print(f"| {label}, {dc}-D contexts | {t(o)} | {t(q['s'])} ({q['iterations']} L-BFGS-B iterations, {q['converged']} converged) | {q['s'] / o:.0f}× |")
PY

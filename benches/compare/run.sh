#!/usr/bin/env bash
# One run of the criterion update benchmark and of the NumPy/SciPy prototype
# (prototype.py) on the same machine, back to back, and a Markdown table of both.
# The prototype runs in a private venv (target/compare-venv) with numpy and scipy from PyPI.
# Usage: benches/compare/run.sh [repeats of the 2-D prototype update, default 5] [3-D, default 1; 0 skips it]
set -euo pipefail
cd "$(dirname "$0")/../.."
. benches/compare/venv.sh
cargo bench -p empowered --bench update >target/compare-criterion.log 2>&1
proto=$("$venv/bin/python" benches/compare/prototype.py "${1:-5}" "${2:-1}")
median() { # criterion's median estimate in seconds
    "$venv/bin/python" -c "import json,sys; print(json.load(open(sys.argv[1]))['median']['point_estimate'] * 1e-9)" \
        "target/criterion/$1/new/estimates.json"
}
ours2=$(median empowered_update_n50_d30_k20_grid64x64)
ours3=$(median empowered_3d/empowered_update_n50_d30_k20_grid64x64x64)
"$venv/bin/python" - "$proto" "$ours2" "$ours3" <<'PY'
import json, sys
p = json.loads(sys.argv[1]); o2, o3 = float(sys.argv[2]), float(sys.argv[3])
def t(s): return f"{s * 1e3:.3g} ms" if s < 1 else f"{s:.3g} s"
print(f"NumPy {p['numpy']}, SciPy {p['scipy']}; medians of one run on this machine\n")
print("| Empowered Skills update (N = 50, d = 30, k = 20) | ours (criterion median) | NumPy/SciPy prototype (median) | ratio |")
print("|---|---|---|---|")
print(f"| 2-D outcomes, 64×64 grid | {t(o2)} | {t(p['empowered_2d_s'])} ({p['empowered_2d_iterations']} L-BFGS-B iterations, {p['empowered_2d_converged']} converged) | {p['empowered_2d_s'] / o2:.0f}× |")
if p['empowered_3d_iterations'] > 0:
  print(f"| 3-D outcomes, 64³ grid | {t(o3)} | {t(p['empowered_3d_s'])} ({p['empowered_3d_iterations']} L-BFGS-B iterations, {p['empowered_3d_converged']} converged) | {p['empowered_3d_s'] / o3:.0f}× |")
PY

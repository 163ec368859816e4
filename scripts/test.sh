#!/usr/bin/env bash
# The project's single test command: the Rust workspace's tests, then the Python package
# built as a wheel, installed into its own virtual environment (dependencies from PyPI by
# python/pyproject.toml), and its pytest suite. Needs only `cargo` and `python3` (with venv and pip).
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
cd "$ROOT"

cargo test --workspace

VENV="${EMPOWERED_VENV:-$ROOT/target/pyvenv/test}"
if [ ! -x "$VENV/bin/python" ]; then
    python3 -m venv "$VENV"
fi
# The package is tested as users get it: a wheel is built (`pip wheel`, which runs maturin
# in release mode) and installed, not the source folder.
WHEELS="$ROOT/target/wheels"
rm -rf "$WHEELS"
"$VENV/bin/python" -m pip wheel --quiet --disable-pip-version-check --no-deps -w "$WHEELS" "$ROOT/python"
WHEEL="$(ls "$WHEELS"/empowered_skills-*.whl)"
"$VENV/bin/python" -m pip install --quiet --disable-pip-version-check "$WHEEL[test]"
"$VENV/bin/python" -m pip install --quiet --disable-pip-version-check --force-reinstall --no-deps "$WHEEL"
export EMPOWERED_WHEEL="$WHEEL"

# pytest runs outside python/, so that the installed package (not the source folder,
# which lacks the compiled extension) is imported, by pytest and by Ray's workers alike.
cd "$VENV"
set +e
"$VENV/bin/python" -m pytest -p no:cacheprovider "$ROOT/python/tests"
rc=$?
set -e
if [ "$rc" -eq 5 ]; then
    echo "pytest collected no tests: failing" >&2
    exit 1
fi
exit "$rc"

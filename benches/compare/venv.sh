# Sourced by the comparison scripts from the repository root: the private venv
# (target/compare-venv) with numpy and scipy from PyPI, made on first use; sets $venv.
venv=target/compare-venv
if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv"
    "$venv/bin/pip" install --quiet numpy scipy
fi
# One core for every measurement: criterion's updates are single-threaded, so BLAS is too.
export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1

#!/usr/bin/env bash
# Creates target/bench-venv with what python/numpy_model_build.py needs (numpy, pandas),
# for `cargo bench -p phalanx --bench model_build_vs_numpy`. Separate from the project's
# other Python environment on purpose: the lead merges them.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="$root/target/bench-venv"
python3 -m venv "$venv"
"$venv/bin/pip" install --quiet --upgrade pip
"$venv/bin/pip" install --quiet -r "$root/python/requirements-bench.txt"
"$venv/bin/python" -c "import numpy, pandas; print('bench venv:', '$venv', 'numpy', numpy.__version__, 'pandas', pandas.__version__)"

#!/usr/bin/env bash
# Create benchmarks/peers/.venv-morl with morl-baselines (the peer CAPQL of benchmarks/perf.py), isolated from
# the project's own env: morl-baselines pulls wandb, pymoo and more.
#
#     bash benchmarks/peers/setup_peers.sh            # then: python benchmarks/perf.py
#
# torch is installed first and alone (the CPU wheel), so that resolving morl-baselines never pulls a CUDA torch.
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
VENV="${MORL_VENV:-$HERE/.venv-morl}"
PYTHON="${PYTHON:-python3}"

"$PYTHON" -m venv "$VENV"
"$VENV/bin/python" -m pip install --upgrade pip
"$VENV/bin/python" -m pip install "$(grep -E '^torch==' "$HERE/requirements.txt")"
"$VENV/bin/python" -m pip install -r "$HERE/requirements.txt"
"$VENV/bin/python" - <<'PY'
import torch
import morl_baselines
from morl_baselines.multi_policy.capql.capql import CAPQL  # noqa: F401

assert torch.version.cuda is None, f"a CUDA torch was installed ({torch.__version__}): reinstall the CPU wheel"
print(f"morl-baselines ready: torch {torch.__version__}")
PY
echo "peer venv: $VENV"

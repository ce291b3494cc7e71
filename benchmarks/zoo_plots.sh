#!/usr/bin/env bash
# Usage: PATH=$PWD/.venv/bin:$PATH bash benchmarks/zoo_plots.sh <suite log dir> <scratch dir> <output dir>  (mo-hopper-2obj-v5 runs)
# Gather the suite's runs into rl-zoo3's layout (<folder>/<algo>/<env>_<n>/evaluations.npz) and plot them with rl-zoo3
set -euo pipefail
log=$1; view=$2; out=$(mkdir -p "$3" && cd "$3" && pwd)
rm -rf "$view"; mkdir -p "$view" "$out"
for run in "$log"/*/mo-hopper-2obj-v5/seed_*; do
  algo=$(basename "$(dirname "$(dirname "$run")")"); seed=${run##*seed_}
  mkdir -p "$view/$algo/sb3_morl-mo-hopper-2obj-v5_$((seed + 1))"
  cp "$(ls "$run"/*/*/evaluations.npz | head -1)" "$view/$algo/sb3_morl-mo-hopper-2obj-v5_$((seed + 1))/"
done
cd "$view"
# all_plots only shows its figure: under Agg, plt.show saves it instead
MPLBACKEND=Agg python - "$out/all_plots.png" <<'PY'
import runpy, sys
import matplotlib.pyplot as plt
target = sys.argv[1]
plt.show = lambda *args, **kwargs: plt.gcf().savefig(target, dpi=100, bbox_inches="tight")
sys.argv = ["all_plots", "-a", *"capql hpr_capql sac hpr_sac tqc hpr_tqc".split(), "-e", "mo-hopper-2obj-v5", "-f", ".",
            "-o", "all_plots"]
runpy.run_module("rl_zoo3.plots.all_plots", run_name="__main__")
PY
MPLBACKEND=Agg python -m rl_zoo3.plots.plot_from_file -i all_plots.pkl -o "$out/zoo_plot_from_file.png" --format png --no-million

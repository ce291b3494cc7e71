"""
Render a run's TensorBoard CUSTOM SCALARS dashboard to a PNG, without a browser.

    python benchmarks/dashboard.py runs/HPR-CAPQL_1 -o dashboard.png

Reads the layout that ``MOEvalCallback`` writes into the event file (``custom_scalars__config__``; runs from before
the callback wrote one get its ``DASHBOARD``), then draws every chart of the layout as TensorBoard does: one panel
per chart, one line per logged tag that matches one of the chart's tag regexes.
"""

import argparse
import re
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
from tensorboard.backend.event_processing.event_file_loader import EventFileLoader
from tensorboard.plugins.custom_scalar import layout_pb2

from sb3_morl.common.callbacks import DASHBOARD
from sb3_morl.zoo.report import read_scalars

LAYOUT_TAG = "custom_scalars__config__"


def read_layout(run_dir: Path) -> dict[str, dict[str, list[str]]]:
    """``{category: {chart title: [tag regexes]}}`` from the run's event files, else ``MOEvalCallback.DASHBOARD``'s."""
    for events in sorted(run_dir.glob("**/events.out.tfevents.*")):
        for event in EventFileLoader(str(events)).Load():
            for value in event.summary.value:
                if value.tag == LAYOUT_TAG:
                    layout = layout_pb2.Layout.FromString(value.tensor.string_val[0])
                    return {
                        category.title: {chart.title: list(chart.multiline.tag) for chart in category.chart}
                        for category in layout.category
                    }
    return {category: {title: list(spec[1]) for title, spec in charts.items()} for category, charts in DASHBOARD.items()}


def render(run_dir: Path, out: Path) -> Path:
    """Draw the dashboard of the run in ``run_dir`` (a TensorBoard run folder) into ``out``."""
    scalars = read_scalars(run_dir, prefix="")
    logged = list(dict.fromkeys(scalars["tag"]))
    charts = [
        (category, title, patterns) for category, group in read_layout(run_dir).items() for title, patterns in group.items()
    ]
    n_cols = 3
    n_rows = (len(charts) + n_cols - 1) // n_cols
    figure, axes = plt.subplots(n_rows, n_cols, figsize=(5.2 * n_cols, 3.3 * n_rows), squeeze=False, layout="constrained")
    for ax, (category, title, patterns) in zip(axes.ravel(), charts, strict=False):
        tags = [tag for tag in logged if any(re.fullmatch(pattern, tag) for pattern in patterns)]
        for tag in tags:
            series = scalars[scalars["tag"] == tag].sort_values("step", kind="stable")
            ax.plot(series["step"], series["value"], label=tag, linewidth=1.2)
        ax.set_title(f"{category}: {title}", fontsize=9)
        ax.grid(alpha=0.3)
        if tags:
            ax.legend(fontsize=7)
        else:
            ax.text(0.5, 0.5, "not logged", ha="center", va="center", transform=ax.transAxes, color="grey")
    for ax in axes.ravel()[len(charts) :]:
        ax.set_visible(False)
    figure.suptitle(f"CUSTOM SCALARS: {run_dir.name}")
    out.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(out, dpi=90)
    plt.close(figure)
    return out


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("run_dir", type=Path, help="a TensorBoard run folder (e.g. runs/HPR-CAPQL_1)")
    parser.add_argument("-o", "--out", type=Path, default=Path("dashboard.png"))
    args = parser.parse_args(argv)
    print(render(args.run_dir, args.out))


if __name__ == "__main__":
    main()

"""
``python benchmarks/mo_tuning.py REPORT.csv``: a Markdown table of a ``train.py -optimize`` study's trials, the best
first (the samplers and the trial callback: ``sb3_morl.zoo.hyperparams_opt``).
"""

import argparse

import pandas as pd


def trials_table(report_csv: str) -> str:
    """
    A Markdown table of a study's ``report_*.csv``: a row per trial, the best first: state, score(s), the final
    metrics (``user_attrs_*``), the sampled parameters.
    """
    trials = pd.read_csv(report_csv)
    scores = [column for column in trials.columns if column == "value" or column.startswith("values_")]
    metrics = [f"user_attrs_{name}" for name in ("hypervolume", "eum", "cardinality", "conditioned_utility")]
    columns = [*scores, *(column for column in metrics if column in trials.columns)]
    columns += [column for column in trials.columns if column.startswith("params_")]
    trials = trials.sort_values(scores[0], ascending=False, na_position="last")[["number", "state", *columns]]
    header = ["trial", "state", *(column.removeprefix("user_attrs_").removeprefix("params_") for column in columns)]
    lines = ["| " + " | ".join(header) + " |", "| " + " | ".join(["---"] * len(header)) + " |"]
    for row in trials.astype(object).values.tolist():  # NaN: a pruned trial has no final metric
        lines.append("| " + " | ".join("—" if x != x else f"{x:.6g}" if isinstance(x, float) else str(x) for x in row) + " |")
    return "\n".join(lines)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description="Print a Markdown table of a study's report CSV, the best trial first.")
    parser.add_argument("report_csv", help="report_*.csv written by benchmarks/train.py -optimize")
    print(trials_table(parser.parse_args().report_csv))

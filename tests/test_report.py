"""sb3_morl.zoo.report (benchmarks/report.py) on synthetic evaluation files."""

import csv
import json
import runpy
import sys

import matplotlib.pyplot as plt
import numpy as np
import pytest
import yaml
from scipy import stats
from torch.utils.tensorboard import SummaryWriter

from sb3_morl.common.metrics import hypervolume, sparsity
from sb3_morl.zoo import report
from tests.conftest import PNG_MAGIC, REPO, write_evaluations


def test_report_synthetic(tmp_path):
    log_dir = tmp_path / "logs"
    task = "mo-hopper-2obj-v5"
    final_hv = {"capql": [1.0e6, 2.0e6, 4.0e6], "hpr_capql": [5.0e6, 6.0e6, 8.5e6]}
    final_eum = {"capql": [100.0, 200.0, 300.0], "hpr_capql": [150.0, 250.0, 500.0]}
    final_sparsity = {"capql": [10.0, 20.0, 30.0], "hpr_capql": [40.0, 50.0, 60.0]}
    last_scale = {"capql": [2.0, 2.2, 2.4], "hpr_capql": [2.0, 2.1, 2.9]}  # the final returns, so the utilities
    timesteps = [1000, 2000, 3000]
    for algo in final_hv:
        for seed in range(3):
            run = log_dir / algo / task / f"seed_{seed}" / algo / f"sb3_morl-{task}_1"
            write_evaluations(
                run,
                timesteps,
                hypervolume=[0.0, 3.0e6 if (algo, seed) == ("capql", 0) else 0.5e6, final_hv[algo][seed]],
                eum=[0.0, 50.0, final_eum[algo][seed]],
                sparsity=[5.0, 5.0, final_sparsity[algo][seed]],
                last_scale=last_scale[algo][seed],
            )
    # An exported run (suite.py --results-dir) has its run.json: wall time and commit reach the per-run table
    record = {"wall_s": 600.0, "commit": "abcdef0123", "machine": "AMD EPYC, 2 CPUs, vm", "precision": "bf16"}
    (log_dir / "capql" / task / "seed_2" / "run.json").write_text(json.dumps(record))
    # An earlier, shorter attempt of one run is ignored (the furthest-reaching one is kept)
    write_evaluations(log_dir / "capql" / task / "seed_0" / "capql" / f"sb3_morl-{task}_0", [1000], hypervolume=[9e9])
    # A second task with one seed per algorithm: no p-value, no std
    for algo, hv in (("capql", 2e6), ("hpr_capql", 1e6)):
        write_evaluations(log_dir / algo / "mo-swimmer-v5" / "seed_0" / "x", [1000], hypervolume=[hv])

    results = report.write_report(log_dir, tmp_path / "out")
    text = results.read_text()

    # Hand computation: mean, sample std, Welch's t-test
    hv_capql, hv_hpr = np.array(final_hv["capql"]) / 1e6, np.array(final_hv["hpr_capql"]) / 1e6
    p_value = stats.ttest_ind(hv_hpr, hv_capql, equal_var=False).pvalue
    assert np.isclose(np.mean(hv_capql), 7 / 3) and np.isclose(np.std(hv_capql, ddof=1), np.sqrt(7 / 3))
    assert f"{np.mean(hv_capql):.4f} ± {np.std(hv_capql, ddof=1):.4f}" == "2.3333 ± 1.5275"
    rows = [line for line in text.splitlines() if line.startswith("|")]
    (table_2,) = [block for block in text.split("\n\n") if block.startswith("| Environment | Algorithm | EUM")]
    table = [[cell.strip() for cell in row.strip().strip("|").split("|")] for row in table_2.splitlines()]
    header = table[0]
    assert header[2:10] == ["EUM ↑", "paper", "Sparsity ↓", "paper", "HV (×10⁶) ↑", "paper", "HV p", "paper"]  # noqa: RUF001
    assert header[10:] == ["EUM p", "Conditioned utility ↑", "utility p"]
    column = {name: index for index, name in enumerate(header) if name != "paper"}
    capql_row = next(row for row in table if row[:2] == [task, "CAPQL (n=3)"])
    hpr_row = next(row for row in table if row[1] == "HPR-CAPQL (n=3)")
    assert capql_row[2:8] == [
        "200.0 ± 100.0",
        "2370.5 ± 634.7",
        "**20.0 ± 10.0**",
        "84.6 ± 76.8",
        "2.3333 ± 1.5275",
        "4.7534 ± 2.3900",
    ]
    assert hpr_row[column["HV (×10⁶) ↑"]] == f"**{np.mean(hv_hpr):.4f} ± {np.std(hv_hpr, ddof=1):.4f}**"  # noqa: RUF001
    assert hpr_row[column["EUM ↑"]] == "**300.0 ± 180.3**" and hpr_row[column["EUM ↑"] + 1] == "2942.7 ± 143.8"
    marker = "*" if 0.01 <= p_value < 0.05 else "**" if p_value < 0.01 else ""
    assert hpr_row[column["HV p"]] == f"{p_value:.4f} {marker}".strip()
    assert 0.01 < p_value < 0.05  # so the marker checked above is '*'
    assert hpr_row[column["HV p"] + 1] == "0.0749"  # the paper's hopper p-value
    eum_p = stats.ttest_ind(final_eum["hpr_capql"], final_eum["capql"], equal_var=False).pvalue
    assert hpr_row[column["EUM p"]].split()[0] == f"{eum_p:.4f}"
    # The conditioned utility from the returns: w_i = (f_i, 1 - f_i), R_i = 100 s (f_i, 1 - f_i) at the last evaluation
    fractions = np.linspace(0, 1, 4)
    utility = {
        algo: [100.0 * scale * np.mean(fractions**2 + (1 - fractions) ** 2) for scale in last_scale[algo]]
        for algo in last_scale
    }
    utility_p = stats.ttest_ind(utility["hpr_capql"], utility["capql"], equal_var=False).pvalue
    expected_utility = f"{np.mean(utility['hpr_capql']):.1f} ± {np.std(utility['hpr_capql'], ddof=1):.1f}"
    assert hpr_row[column["Conditioned utility ↑"]] == f"**{expected_utility}**"
    assert hpr_row[column["utility p"]].split()[0] == f"{utility_p:.4f}"
    # mo-swimmer-v5: single seeds, CAPQL has the better HV, no p-value; the paper's swimmer numbers beside
    swimmer_rows = [row for row in table if row[0] == "mo-swimmer-v5" or row[1].endswith("(n=1)")]
    assert swimmer_rows[0][column["HV (×10⁶) ↑"]] == "**2.0000**" and swimmer_rows[1][column["HV p"]] == "—"  # noqa: RUF001
    assert swimmer_rows[1][column["HV p"] + 1] == "0.2926"
    # Final row: HPR-CAPQL better on EUM in 2 tasks? hopper yes, swimmer tie (10 vs 10) -> no; the paper's counts
    # over the same two tasks beside (EUM: hopper yes, swimmer no; sparsity: swimmer; HV: both)
    wins = next(row for row in table if row[0] == "**HPR-CAPQL better (of 2)**")
    assert wins[2:9] == ["**1**", "1", "**0**", "1", "**1**", "2", "—"]
    assert wins[column["Conditioned utility ↑"]] == "**1**"
    # Every run, with the wall time, commit, CPU and precision of its run.json
    run_rows = [row for row in rows if row.startswith(f"| {task} | CAPQL | 2 | 3,000 |")]
    assert len(run_rows) == 1 and run_rows[0].rstrip().endswith("| 10.0 | `abcdef0` | AMD EPYC | bf16 |")
    assert "| 300.0 | 4.0000 | 4.0000 at 3,000 | 30.0 |" in run_rows[0]  # monotone: the peak is the last evaluation
    # CAPQL seed 0 peaked at 3e6 after 2,000 steps and ended at 1e6
    (collapsed,) = [row for row in rows if row.startswith(f"| {task} | CAPQL | 0 | 3,000 |")]
    assert "| 1.0000 | 3.0000 at 2,000 |" in collapsed
    assert collapsed.rstrip().endswith("| — | — | — | — |")  # no run.json: wall time, commit, CPU, precision unknown
    # What a user gets: from the stored returns and weights (write_evaluations: 4 weights, returns on a line)
    with np.load(log_dir / "capql" / task / "seed_1" / "capql" / f"sb3_morl-{task}_1" / "evaluations.npz") as data:
        stored_utility = np.mean(np.sum(data["returns"][-1] * data["weights"], axis=1))
    assert stored_utility == pytest.approx(utility["capql"][1])
    user_rows = [row for row in rows if row.startswith(f"| {task} | CAPQL (n=3) | 4.0 ")]
    capql_utility = np.array(utility["capql"])  # by hand above
    assert len(user_rows) == 1 and f"| {capql_utility.mean():.1f} ± {capql_utility.std(ddof=1):.1f} |" in user_rows[0]

    out = tmp_path / "out"
    metrics = ("eum", "hypervolume", "sparsity", "conditioned_utility")
    expected = [out / "curves" / f"{t}_{m}.png" for t in (task, "mo-swimmer-v5") for m in metrics]
    expected += [out / "fronts" / f"{t}.png" for t in (task, "mo-swimmer-v5")]
    expected += [out / f"curves_{m}.png" for m in metrics] + [out / "pareto_fronts.png"]
    for path in expected:
        assert path.read_bytes()[:8] == PNG_MAGIC, path
        assert f"]({path.relative_to(out).as_posix()})" in text
    summary = (out / "summary.csv").read_text().splitlines()
    assert len(summary) == 1 + 4 and summary[0].startswith("task,algo,n_seeds")
    # Byte for byte again (issue 27: the committed report reproduces from a clone): tables, CSV and PNGs
    again = report.write_report(log_dir, tmp_path / "again").parent
    written = sorted(path.relative_to(out) for path in out.rglob("*") if path.is_file())
    assert written == sorted(path.relative_to(again) for path in again.rglob("*") if path.is_file())
    assert all((out / path).read_bytes() == (again / path).read_bytes() for path in written), "a report differs"


def test_report_reads_plain_zoo_folders(tmp_path):
    # A train.py run without the suite's seed_<n> folders: algo, env and seed come from rl-zoo3's args.yml.
    run = tmp_path / "hpr_capql" / "sb3_morl-mo-swimmer-v5_1"
    write_evaluations(run, [500, 1000], hypervolume=[1.0, 2.0])
    (run / "sb3_morl-mo-swimmer-v5").mkdir()
    (run / "sb3_morl-mo-swimmer-v5" / "args.yml").write_text(
        yaml.dump({"algo": "hpr_capql", "env": "sb3_morl/mo-swimmer-v5", "seed": 7})
    )
    runs = report.load_runs(tmp_path)
    assert [(r.algo, r.task, r.seed) for r in runs] == [("hpr_capql", "mo-swimmer-v5", 7)]


def test_report_reads_exported_runs_below_their_algo_folder(tmp_path):
    # suite --results-dir's <algo>/<task>/seed_<n>/ read from <algo>/: each seed's own args.yml, not a sibling's
    for seed in (0, 1):
        run = tmp_path / "capql" / "mo-swimmer-v5" / f"seed_{seed}"
        write_evaluations(run, [500, 1000], hypervolume=[1.0, 2.0 + seed])
        (run / "args.yml").write_text(yaml.dump({"algo": "capql", "env": "sb3_morl/mo-swimmer-v5", "seed": seed}))
    runs = report.load_runs(tmp_path / "capql")
    assert [(r.algo, r.task, r.seed) for r in runs] == [("capql", "mo-swimmer-v5", 0), ("capql", "mo-swimmer-v5", 1)]
    assert [r.metrics["hypervolume"][-1] for r in runs] == [2.0, 3.0]


def test_report_tells_arm_runs_from_the_plain_runs_beside_them(tmp_path):
    # paper-300k/runs: the paper's <algo>/<task>/seed_<n>/ beside suite --arms' <arm>/<algo>/<task>/seed_<n>/
    task, runs_dir = "mo-walker2d-v5", tmp_path / "results" / "runs"
    final_hv = {"capql": [1e6, 2e6], "hpr_capql": [3e6, 4e6], "capql_layer_norm": [5e6, 7e6]}
    for arm, hvs in final_hv.items():
        for seed, hv in enumerate(hvs):
            folder = runs_dir / arm if arm != "capql_layer_norm" else runs_dir / arm / "capql"
            write_evaluations(folder / task / f"seed_{seed}", [1000, 2000], hypervolume=[0.0, hv])
    runs = report.load_runs(tmp_path / "results")
    assert [(r.arm, r.algo, r.seed) for r in runs] == [
        ("capql", "capql", 0),
        ("capql", "capql", 1),
        ("hpr_capql", "hpr_capql", 0),
        ("hpr_capql", "hpr_capql", 1),
        ("capql_layer_norm", "capql", 0),
        ("capql_layer_norm", "capql", 1),
    ]
    # One arm's folder alone: its runs are the algorithm's
    assert {r.arm for r in report.load_runs(runs_dir / "capql_layer_norm")} == {"capql"}

    text = report.write_report(tmp_path / "results", tmp_path / "out").read_text()
    assert "| mo-walker2d-v5 | CAPQL (n=2) |" in text and "| CAPQL-LN (n=2) |" in text  # three rows, not two
    (table,) = [block for block in text.split("\n\n") if block.startswith("| Environment | Arm |")]
    header, _, row = (line.strip("|").split("|") for line in table.splitlines())
    assert [cell.strip() for cell in header[2:5]] == ["HV (×10⁶) ↑", "p vs CAPQL", "p vs HPR-CAPQL"]  # noqa: RUF001
    cells = [cell.strip() for cell in row]
    p_capql = stats.ttest_ind([5.0, 7.0], [1.0, 2.0], equal_var=False).pvalue
    p_hpr = stats.ttest_ind([5.0, 7.0], [3.0, 4.0], equal_var=False).pvalue
    assert cells[:3] == ["mo-walker2d-v5", "CAPQL-LN (n=2)", "6.0000 ± 1.4142"]
    assert [cell.split()[0] for cell in cells[3:5]] == [f"{p_capql:.4f}", f"{p_hpr:.4f}"]


def test_arms_keep_capql_first_on_every_task_whichever_arms_the_first_task_has(tmp_path):
    # halfcheetah (first by name) with only the -LN-umin arm must not move that arm ahead of CAPQL on hopper
    write_evaluations(tmp_path / "capql_layer_norm_utility_min" / "capql" / "mo-halfcheetah-v5" / "seed_0", [1000], [1e6])
    for arm in ("capql", "hpr_capql"):
        write_evaluations(tmp_path / arm / "mo-hopper-2obj-v5" / "seed_0", [1000], [1e6])
    write_evaluations(tmp_path / "capql_layer_norm_utility_min" / "capql" / "mo-hopper-2obj-v5" / "seed_0", [1000], [1e6])
    grouped = report.group(report.split_by_arm(report.load_runs(tmp_path)))
    assert list(grouped["mo-hopper-2obj-v5"]) == ["capql", "hpr_capql", "capql_layer_norm_utility_min"]
    assert list(grouped["mo-halfcheetah-v5"]) == ["capql_layer_norm_utility_min"]


def test_an_arm_has_one_colour_on_every_task_and_ten_arms_ten_colours(tmp_path):
    arms = [arm for arm in report.DISPLAY_NAMES if "capql" in arm]
    assert len(arms) == 10 and len({report.colour(arm, arms) for arm in arms}) == 10
    for arm in arms:
        folder = tmp_path / arm if arm in ("capql", "hpr_capql") else tmp_path / arm / arm.split("_layer")[0]
        write_evaluations(folder / "mo-hopper-2obj-v5" / "seed_0", [1000, 2000], [1e6, 2e6])
    write_evaluations(tmp_path / arms[-1] / "hpr_capql" / "mo-walker2d-v5" / "seed_0", [1000, 2000], [1e6, 2e6])
    grouped = report.group(report.split_by_arm(report.load_runs(tmp_path)))
    frame, names = report.load_frame(grouped), report.arm_names(grouped)
    colours = {}
    for task in grouped:
        _, ax = plt.subplots()
        report.plot_curves(ax, grouped[task], frame, "eum", task, names)
        colours[task] = dict(zip(grouped[task], (line.get_color() for line in ax.get_lines()), strict=True))
        plt.close("all")
    assert colours["mo-walker2d-v5"] == {arms[-1]: colours["mo-hopper-2obj-v5"][arms[-1]]}


def test_across_tasks_table_normalises_by_the_papers_capql(tmp_path):
    # rliable's IQM and mean over the (runs, tasks) matrix of final HV / the paper's CAPQL HV on each task
    hv = {"mo-hopper-2obj-v5": [2e6, 4e6, 6e6, 8e6], "mo-walker2d-v5": [1e6, 1e6, 2e6, 3e6]}
    for task, values in hv.items():
        for seed, value in enumerate(values):
            write_evaluations(tmp_path / "capql" / task / f"seed_{seed}", [1000], hypervolume=[value])
    write_evaluations(tmp_path / "hpr_capql" / "mo-walker2d-v5" / "seed_0", [1000], hypervolume=[1e6])  # one task only
    grouped = report.group(report.split_by_arm(report.load_runs(tmp_path)))
    table = report.across_tasks_table(grouped, report.load_frame(grouped), reps=200)
    (row,) = [line for line in table.splitlines() if line.startswith("| CAPQL |")]  # HPR-CAPQL: not on every task
    cells = [cell.strip() for cell in row.strip("|").split("|")]
    scores = np.concatenate([np.array(hv[task]) / 1e6 / report.PAPER_TABLE2[task]["capql"]["hypervolume"][0] for task in hv])
    assert cells[1:3] == ["2", "4"]
    assert cells[3].split()[0] == f"{stats.trim_mean(scores, 0.25):.3f}" and cells[4].split()[0] == f"{scores.mean():.3f}"
    low, high = (float(x) for x in cells[4].split(maxsplit=1)[1].strip("[]").split(","))
    assert low <= scores.mean() <= high
    assert report.across_tasks_table({"mo-walker2d-v5": grouped["mo-walker2d-v5"]}, report.load_frame(grouped)) == ""


def test_paper_table_tests_each_arm_against_its_algorithms_row_of_the_paper(tmp_path):
    # Welch's t-test from the two summaries; a LayerNorm arm of CAPQL meets the paper's CAPQL, a lone seed no p-value
    task, runs_dir = "mo-walker2d-v5", tmp_path / "runs"
    for seed, (hv, eum) in enumerate([(1e6, 900.0), (2e6, 1100.0), (4e6, 1300.0)]):
        write_evaluations(runs_dir / "capql_layer_norm" / "capql" / task / f"seed_{seed}", [1000], [hv], eum=[eum])
    write_evaluations(runs_dir / "hpr_capql" / task / "seed_0", [1000], [3e6], eum=[1000.0])
    write_evaluations(runs_dir / "capql" / "mo-lunar-lander-v3" / "seed_0", [1000], [1e6])  # not in the paper
    grouped = report.group(report.split_by_arm(report.load_runs(tmp_path)))
    table, p_values = report.paper_table(grouped, report.load_frame(grouped))
    rows = {cells[1]: cells for cells in ([c.strip() for c in line.strip("|").split("|")] for line in table.splitlines()[2:])}
    assert list(rows) == ["HPR-CAPQL (n=1)", "CAPQL-LN (n=3)"]
    paper = report.PAPER_TABLE2[task]["capql"]
    for column, metric, ours in ((2, "hypervolume", [1.0, 2.0, 4.0]), (6, "eum", [900.0, 1100.0, 1300.0])):
        decimals = report.METRICS[metric][3]
        expected = stats.ttest_ind_from_stats(
            np.mean(ours), np.std(ours, ddof=1), 3, *paper[metric], report.PAPER_SEEDS, equal_var=False
        ).pvalue
        cells = rows["CAPQL-LN (n=3)"][column : column + 4]
        assert cells[1] == report.format_cell(*paper[metric], decimals)
        assert cells[2] == f"{np.mean(ours) - paper[metric][0]:+.{decimals}f}" and cells[3].split()[0] == f"{expected:.4f}"
        assert p_values[task, "capql_layer_norm"][f"{metric}_p_value_vs_paper"] == pytest.approx(expected)
    assert rows["HPR-CAPQL (n=1)"][5] == "—" and np.isnan(p_values[task, "hpr_capql"]["eum_p_value_vs_paper"])
    assert report.paper_table({"mo-lunar-lander-v3": grouped["mo-lunar-lander-v3"]}, report.load_frame(grouped))[0] == ""


def test_report_late_table_averages_the_last_tenth_of_each_run(tmp_path):
    # 10 evaluations to 10k steps: the last tenth (>= 9k) holds the last two; a final spike counts half
    task, timesteps = "mo-swimmer-v5", np.arange(1, 11) * 1000
    late_hv = {("capql", 0): (1e6, 1e6), ("capql", 1): (2e6, 4e6), ("hpr_capql", 0): (1e6, 9e6), ("hpr_capql", 1): (3e6, 5e6)}
    for (algo, seed), (before_last, last) in late_hv.items():
        hypervolume = np.full(10, 7e6)
        hypervolume[-2:] = before_last, last
        write_evaluations(tmp_path / algo / task / f"seed_{seed}" / "x", timesteps, hypervolume=hypervolume)
    text = report.write_report(tmp_path, tmp_path / "out").read_text()
    (late,) = [block for block in text.split("\n\n") if block.startswith("| Environment | Algorithm | evaluations |")]
    rows = [[cell.strip() for cell in line.strip("|").split("|")] for line in late.splitlines()[2:]]
    capql, hpr = np.array([1.0, 3.0]), np.array([5.0, 4.0])  # the means of the last two, x10^6
    p_value = stats.ttest_ind(hpr, capql, equal_var=False).pvalue
    assert rows[0][:4] == [task, "CAPQL (n=2)", "2", f"{capql.mean():.4f} ± {capql.std(ddof=1):.4f}"]
    assert rows[1][1:5] == ["HPR-CAPQL (n=2)", "2", f"{hpr.mean():.4f} ± {hpr.std(ddof=1):.4f}", report.p_value_text(p_value)]
    assert rows[0][4] == ""  # no p-value for the baseline


def test_compare_arms_table_parity_and_curves(tmp_path, capsys):
    task = "mo-hopper-2obj-v5"
    finals = {"fp32": [1.0e6, 2.0e6, 3.0e6], "bf16": [1.5e6, 2.5e6, 2.0e6], "broken": [9.0e6, 9.5e6, 10.0e6]}
    arms = []
    for arm, hypervolumes in finals.items():
        for seed, hv in enumerate(hypervolumes):
            seed_dir = tmp_path / arm / "hpr_capql" / task / f"seed_{seed}"
            write_evaluations(seed_dir / "hpr_capql" / f"sb3_morl-{task}_1", [1000, 2000], hypervolume=[0.0, hv])
            with SummaryWriter(str(seed_dir / "tb" / "run_1")) as writer:
                for step, scale in ((1000, 1.0), (1500, 10.0), (2000, 2.0)):
                    writer.add_scalar("train/critic_loss", scale * (1.0 + seed), step)
        arms.append((arm, tmp_path / arm))
    path = report.write_comparison(arms, tmp_path / "out", parity=True, scalars=["train/critic_loss"], rliable=True)
    rows = {line.split(" | ")[2]: line for line in path.read_text().splitlines() if line.startswith(f"| {task}")}
    p_value = stats.ttest_ind(np.array(finals["bf16"]) / 1e6, np.array(finals["fp32"]) / 1e6, equal_var=False).pvalue
    assert "2.000 ± 1.000" in rows["fp32"] and rows["fp32"].endswith("| baseline |")
    assert f"| {p_value:.3f} |" in rows["bf16"] and rows["bf16"].endswith("| yes |")  # within 1 std, p > 0.2
    assert rows["broken"].endswith("| **no** |")
    # What a user gets, by hand: w_i = (f_i, 1 - f_i), final R_i = 200 (f_i, 1 - f_i), the synthetic EUM 10
    fractions = np.linspace(0, 1, 4)
    utility = np.mean(200.0 * (fractions**2 + (1 - fractions) ** 2))
    header = next(line for line in path.read_text().splitlines() if line.startswith("| task |"))
    assert "| utility ratio | sparsity | archive HV (×10⁶) |" in header and "| p ratio |" in header  # noqa: RUF001
    with open(tmp_path / "out" / "summary.csv") as handle:
        summary = {row["arm"]: row for row in csv.DictReader(handle)}
    assert float(summary["fp32"]["conditioned_utility_mean"]) == pytest.approx(utility)
    assert float(summary["fp32"]["utility_ratio_mean"]) == pytest.approx(utility / 10.0)
    assert float(summary["fp32"]["sparsity_mean"]) == 1.0
    figure = tmp_path / "out" / f"curves_{task}.png"
    assert figure.read_bytes().startswith(PNG_MAGIC)
    run = report.load_runs(tmp_path / "fp32")[1]
    scalars = report.run_scalars(run)  # from the suite folder's tb/, two folders above the evaluations
    assert list(scalars["tag"]) == ["train/critic_loss"] * 3 and list(scalars["step"]) == [1000, 1500, 2000]
    assert np.allclose(scalars["value"], np.array([1.0, 10.0, 2.0]) * (1 + run.seed))
    # Every run's scalar in three numbers: the first tenth of its steps, the peak and when, the last tenth
    assert f"| {task} | bf16 | 1 | `train/critic_loss` | 2 | 20 at 1,500 | 4 |" in path.read_text()
    # rliable's IQM and bootstrap interval: with 3 seeds the IQM is the mean
    assert f"| {task} | fp32 | 3 | 10.0 [10.0, 10.0] | 2.000 [1.000, 3.000] |" in path.read_text()
    for argv, message in (
        (["--arms", "only=" + str(tmp_path / "fp32"), "-o", str(tmp_path / "x")], "at least two LABEL=LOG_DIR arms"),
        (["--arms", f"a={tmp_path}", f"b={tmp_path}"], "--arms needs -o/--out-dir"),
        ([str(tmp_path), "--arms", f"a={tmp_path}", f"b={tmp_path}"], "give either a log folder"),
        ([], "give either a log folder"),
        ([str(tmp_path), "--parity"], "--parity judges arms"),
        (["--arms", "no-label"], "arms are LABEL=LOG_DIR"),
    ):
        with pytest.raises(SystemExit):
            report.main(argv)
        assert message in capsys.readouterr().err


def test_compare_arms_of_different_algorithms(tmp_path):
    task = "mo-hopper-2obj-v5"
    for arm, algo, hv in (("base", "capql", [1e6, 2e6]), ("hpr", "hpr_capql", [3e6, 4e6])):
        for seed, value in enumerate(hv):
            # hopper's time limit is 1000 steps: seed 0 of each arm has 1 of 4 weights there, seed 1 has 3
            lengths = [[1000, 500, 250, 250]] if seed == 0 else [[1000, 1000, 1000, 200]]
            write_evaluations(tmp_path / arm / algo / task / f"seed_{seed}", [1000], hypervolume=[value], lengths=lengths)
    grouped = report.group({"base": report.load_runs(tmp_path / "base"), "hpr": report.load_runs(tmp_path / "hpr")})
    assert list(grouped) == [task] and list(grouped[task]) == ["base", "hpr"]
    markdown, rows = report.arms_table(grouped, report.load_frame(grouped), parity=True)
    assert [(row["arm"], row["algo"], row["hypervolume_mean"]) for row in rows] == [
        ("base", "capql", 1.5),
        ("hpr", "hpr_capql", 3.5),
    ]
    assert f"| {task} | HPR-CAPQL | hpr | 0 1 |" in markdown
    # Pooled archives: every seed of every arm evaluated the same 4 points on a line
    archives = report.archive_table(grouped).splitlines()[2:]
    line = np.stack([np.linspace(0, 100, 4), np.linspace(100, 0, 4)], axis=1)
    expected_hv = hypervolume(line, np.array([-100.0, -100.0])) * 1e-6
    assert archives[0] == f"| {task} | base | 2 | 4 | {expected_hv:.3f} | {sparsity(line):.1f} |"
    assert archives[2].startswith(f"| {task} | all arms | 4 | 4 |")
    survival = report.survival_table(grouped).splitlines()[2:]
    mean, std = np.mean([500.0, 800.0]), np.std([500.0, 800.0], ddof=1)
    assert survival[0] == f"| {task} | base | 0 1 | {mean:.1f} ± {std:.1f} | 0.50 ± {np.std([0.25, 0.75], ddof=1):.2f} |"


def test_compare_at_a_smaller_budget(tmp_path, capsys):
    task = "mo-hopper-2obj-v5"
    # A 3000-step arm read at 2000 steps against a 2000-step arm; one long seed stopped at 1000 steps
    for seed, hv in enumerate([1e6, 2e6]):
        write_evaluations(tmp_path / "short" / "hpr_capql" / task / f"seed_{seed}", [1000, 2000], hypervolume=[0.0, hv])
        seed_dir = tmp_path / "long" / "capql" / task / f"seed_{seed}"
        write_evaluations(seed_dir, [1000, 2000, 3000], hypervolume=[0.0, 3 * hv, 9e6])
        with SummaryWriter(str(seed_dir / "tb" / "run_1")) as writer:
            for step in (1000, 2000, 3000):
                writer.add_scalar("train/critic_loss", 1.0, step)
    write_evaluations(tmp_path / "long" / "capql" / task / "seed_2", [1000], hypervolume=[5e6])
    runs = report.load_runs(tmp_path / "long", max_timesteps=2000)
    assert [run.seed for run in runs] == [0, 1] and "seed_2" in capsys.readouterr().err
    assert all(list(run.timesteps) == [1000, 2000] and run.returns.shape[0] == 2 for run in runs)
    assert [run.metrics["hypervolume"][-1] for run in runs] == [3e6, 6e6]
    # The archive is of the evaluations up to the budget: the synthetic returns grow with the evaluation
    whole_run = report.load_runs(tmp_path / "long")[0]
    assert runs[0].metrics["archive_hypervolume"][-1] < whole_run.metrics["archive_hypervolume"][-1]
    assert list(report.run_scalars(runs[0])["step"]) == [1000, 2000]
    arms = [("short", tmp_path / "short"), ("long", tmp_path / "long")]
    path = report.write_comparison(arms, tmp_path / "out", parity=False, scalars=[], max_timesteps=2000)
    assert "at 2000 steps" in path.read_text()
    with open(tmp_path / "out" / "summary.csv") as handle:
        summary = {row["arm"]: row for row in csv.DictReader(handle)}
    assert float(summary["long"]["hypervolume_mean"]) == pytest.approx(4.5) and summary["long"]["seeds"] == "0 1"
    with pytest.raises(SystemExit):
        report.main(
            ["--arms", f"a={tmp_path / 'short'}", f"b={tmp_path / 'long'}", "-o", str(tmp_path / "x"), "--max-timesteps", "0"]
        )
    assert "--max-timesteps must be a positive number of steps, got 0" in capsys.readouterr().err


def test_mean_curve_averages_over_the_steps_every_run_reached():
    # Two runs evaluated every 1000 steps, one stopped at 2000: the mean ends there, over both runs at every step
    long, short = (np.array([1000, 2000, 3000]), np.array([1.0, 2.0, 30.0])), (np.array([1000, 2000]), np.array([3.0, 4.0]))
    steps, values = report.mean_curve([long, short])
    np.testing.assert_array_equal(steps, [1000, 2000])
    np.testing.assert_array_equal(values, [[1.0, 2.0], [3.0, 4.0]])
    # Runs logged at their own steps: interpolated onto the union of their steps in the common range
    steps, values = report.mean_curve([(np.array([0, 10]), np.array([0.0, 10.0])), (np.array([5, 20]), np.array([5.0, 20.0]))])
    np.testing.assert_array_equal(steps, [5, 10])
    np.testing.assert_allclose(values, [[5.0, 10.0], [5.0, 10.0]])
    # Many logged steps: at most max_points evenly spaced ones
    dense = (np.arange(1000), np.arange(1000.0))
    steps, values = report.mean_curve([dense, dense], max_points=200)
    assert len(steps) == 200 and steps[0] == 0 and steps[-1] == 999
    np.testing.assert_allclose(values[0], steps)


def test_interval_estimates_are_rliables_per_column_with_a_seeded_bootstrap():
    from rliable.metrics import aggregate_iqm

    scores = np.array([[1.0, 2.0], [2.0, 2.0], [3.0, 2.0], [4.0, 2.0], [100.0, 2.0]])
    per_column = lambda matrix: np.array([aggregate_iqm(column) for column in matrix.T])  # noqa: E731
    (iqm, low, high), constant = report.interval_estimates(scores, per_column, reps=2000)
    assert iqm == pytest.approx(3.0)  # the middle three of the first column
    assert 1.0 <= low < iqm < high <= 100.0  # the outlier widens the interval, it does not move the IQM
    assert constant == pytest.approx((2.0, 2.0, 2.0))
    # Seeded (rliable resamples with NumPy's global generator): the same interval every time, the global state kept
    np.random.seed(1)
    expected_draw = np.random.rand()
    np.random.seed(1)
    assert report.interval_estimates(scores, per_column, reps=2000)[0] == (iqm, low, high)
    assert np.random.rand() == expected_draw


def test_read_scalars_from_the_export_or_the_event_files(tmp_path):
    with SummaryWriter(str(tmp_path / "tb" / "run_1")) as writer:
        for step in (10, 20):
            writer.add_scalar("train/critic_loss", step / 10, step)
            writer.add_scalar("eval/eum", 5.0, step)
    events = report.read_scalars(tmp_path / "tb")
    assert list(events.itertuples(index=False, name=None)) == [("train/critic_loss", 10, 1.0), ("train/critic_loss", 20, 2.0)]
    assert set(report.read_scalars(tmp_path / "tb", prefix="")["tag"]) == {"train/critic_loss", "eval/eum"}
    (tmp_path / "scalars.csv").write_text("tag,step,value\ntrain/critic_loss,10,0.1\ntrain/ent_coef,10,0.30000000000000004\n")
    exported = report.read_scalars(tmp_path)
    assert exported["value"].tolist() == [0.1, 0.30000000000000004]  # exactly as written
    assert exported["step"].dtype == np.int64


def test_the_benchmarks_script_runs_the_modules_main(tmp_path, monkeypatch, capsys):
    task = "mo-hopper-2obj-v5"
    write_evaluations(tmp_path / "logs" / "capql" / task / "seed_0", [1000, 2000], hypervolume=[1e6, 2e6])
    argv = [str(tmp_path / "logs"), "-o", str(tmp_path / "out")]
    monkeypatch.setattr(sys, "argv", ["report.py", *argv])
    runpy.run_path(str(REPO / "benchmarks" / "report.py"), run_name="__main__")
    assert f"Wrote {tmp_path / 'out' / 'results.md'}" in capsys.readouterr().out
    assert f"| {task} | CAPQL (n=1) |" in (tmp_path / "out" / "results.md").read_text()


def test_report_adds_the_hv_at_a_second_reference_point(tmp_path, capsys):
    # The synthetic returns lie on the line from (0, 100) to (100, 0) times 1..last_scale: at (-100, -100) and at the
    # given (-10, -50) the HV differs; the table holds the final and last-tenth HV at the given one and the Welch p
    task, timesteps = "mo-halfcheetah-v5", np.arange(1, 11) * 1000
    scales = {"capql": [2.0, 3.0], "hpr_capql": [4.0, 5.0]}
    for algo, by_seed in scales.items():
        for seed, scale in enumerate(by_seed):
            write_evaluations(
                tmp_path / algo / task / f"seed_{seed}", timesteps, hypervolume=np.full(10, 1e6), last_scale=scale
            )
    report.main([str(tmp_path), "-o", str(tmp_path / "out"), "--reference", f"{task}=-10,-50"])
    text = (tmp_path / "out" / "results.md").read_text()
    (table,) = [block for block in text.split("\n\n") if block.startswith("| Environment | Algorithm | reference point |")]
    rows = [[cell.strip() for cell in line.strip("|").split("|")] for line in table.splitlines()[2:]]
    grid = np.stack([np.linspace(0, 100, 4), np.linspace(100, 0, 4)], axis=1)
    final = {
        algo: np.array([hypervolume(scale * grid, [-10, -50]) for scale in by_seed]) / 1e6 for algo, by_seed in scales.items()
    }
    p_value = stats.ttest_ind(final["hpr_capql"], final["capql"], equal_var=False).pvalue
    assert rows[0][:4] == [
        task,
        "CAPQL (n=2)",
        "(-10, -50)",
        f"{final['capql'].mean():.4f} ± {final['capql'].std(ddof=1):.4f}",
    ]
    assert rows[1][2:5] == [
        "",
        f"{final['hpr_capql'].mean():.4f} ± {final['hpr_capql'].std(ddof=1):.4f}",
        report.p_value_text(p_value),
    ]
    # The last tenth (>= 9k steps) holds the last two evaluations, the returns there scaled by 1 + (scale - 1) * 8 / 9
    late = {
        algo: np.array(
            [np.mean([hypervolume(x * grid, [-10, -50]) for x in (1 + (scale - 1) * 8 / 9, scale)]) for scale in by_seed]
        )
        for algo, by_seed in scales.items()
    }
    late_p_value = stats.ttest_ind(late["hpr_capql"], late["capql"], equal_var=False).pvalue
    assert rows[0][5:] == [f"{late['capql'].mean() / 1e6:.4f} ± {late['capql'].std(ddof=1) / 1e6:.4f}", ""]
    assert rows[1][6] == report.p_value_text(late_p_value) and rows[1][5] != rows[1][3]
    with open(tmp_path / "out" / "summary.csv") as handle:
        summary = {row["algo"]: row for row in csv.DictReader(handle)}
    assert summary["capql"]["cleared_reference"] == "-10 -50"
    assert np.isclose(float(summary["hpr_capql"]["cleared_hypervolume_mean"]), final["hpr_capql"].mean())
    assert np.isclose(float(summary["hpr_capql"]["cleared_hypervolume_p_value_vs_capql"]), p_value)
    # Without --reference the task's CLEARED_REFERENCES point is used; a task without one gets no table
    report.main([str(tmp_path), "-o", str(tmp_path / "default")])
    assert "| (-100, -6000) |" in (tmp_path / "default" / "results.md").read_text()
    assert report.cleared_reference_table(report.group(report.split_by_arm(report.load_runs(tmp_path))), {}) == ("", {})
    with pytest.raises(ValueError, match="reference point of mo-halfcheetah-v5 must have 2 values"):
        report.write_report(tmp_path, tmp_path / "bad", references={task: (-1.0, -1.0, -1.0)})
    for bad in (f"{task}=-100", f"{task}", "=-1,-1", f"{task}=-1,x", f"{task}=-1,nan"):
        with pytest.raises(SystemExit):
            report.main([str(tmp_path), "--reference", bad])
        assert "--reference is TASK=R1,R2" in capsys.readouterr().err

"""benchmarks/diagnose_stability.py on synthetic exported runs and a real checkpoint."""

import csv

import numpy as np
import pytest
import torch as th

from sb3_morl import CAPQL
from tests.conftest import load_script

TASK = "mo-swimmer-v5"
WEIGHTS = np.stack([np.linspace(0, 1, 5), 1 - np.linspace(0, 1, 5)], axis=1)
STEPS = np.arange(1000, 11000, 1000)


def write_run(folder, critic_loss, hypervolume, q_max=None):
    folder.mkdir(parents=True)
    n = len(STEPS)
    np.savez(
        folder / "evaluations.npz",
        timesteps=STEPS,
        weights=WEIGHTS,
        returns=np.full((n, len(WEIGHTS), 2), 2.0),  # one point: archive HV (2 + 100)^2, conditioned utility 2
        hypervolume=np.asarray(hypervolume, dtype=np.float64),
        eum=np.linspace(1, 10, n),
        sparsity=np.zeros(n),
        cardinality=np.ones(n),
        discounted_returns=np.full((n, len(WEIGHTS), 2), 2.0),
    )
    logged = np.arange(500, 10500, 500)
    q_max = np.full(len(logged), 5.0) if q_max is None else q_max
    with open(folder / "scalars.csv", "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["tag", "step", "value"])
        for step, loss, q in zip(logged, critic_loss, q_max, strict=True):
            writer.writerow(["train/critic_loss", step, loss])
            writer.writerow(["train/q_objective_0_max", step, q])
            writer.writerow(["train/log_std_min", step, -2.0 - step / 1000])


def test_screen_tables_name_diverged_seeds_and_first_steps_out_of_range(tmp_path, capsys):
    diagnose = load_script("diagnose_stability")
    results = tmp_path / "runs"
    flat = np.ones(20)
    exploding = np.where(np.arange(500, 10500, 500) >= 6000, 500.0, 1.0)  # x500 from 6000 steps on
    q_rising = np.where(np.arange(500, 10500, 500) >= 4500, 80.0, 5.0)  # x16 from 4500 steps: before the loss
    write_run(results / "plain" / "capql" / TASK / "seed_2", exploding, [1e6] * 5 + [4e6] + [1e6] * 4, q_rising)
    write_run(results / "plain" / "capql" / TASK / "seed_4", flat, [1e6] * 10)
    write_run(results / "remedy" / "capql" / TASK / "seed_2", flat, [2e6] * 10)
    out = tmp_path / "out"
    # remedy seed 2 ran at gamma 0.9 (rl-zoo3's config.yml), the others at CAPQL's default 0.99
    (results / "remedy" / "capql" / TASK / "seed_2" / "config.yml").write_text(
        "!!python/object/apply:collections.OrderedDict\n- - - gamma\n    - 0.9\n"
    )
    diagnose.main([str(results), "-o", str(out), "--reward-bound", "0=0.4", "1=1", "mo-hopper-v5:0=0.01"])
    text = (out / "screen.md").read_text()
    assert text == capsys.readouterr().out
    plain = next(line for line in text.splitlines() if line.startswith(f"| {TASK} | plain | 2, 4 |"))
    assert "| 2 (6k) | 2 (25 %) |" in plain  # seed 2 diverged at 6000 steps and kept 25 % of its peak; seed 4 neither
    assert "| 1.000 ± 0.000 |" in plain  # last-tenth HV (the evaluation at 10k) of both seeds, x10^6
    assert "| 38 ± 53 % |" in plain  # drops from the peak: 75 % and 0 %
    assert plain.endswith("| 0.010 ± 0.000 | 2.0 ± 0.0 |")  # the archive's HV and the utility, from the returns
    remedy = next(line for line in text.splitlines() if line.startswith(f"| {TASK} | remedy | 2 |"))
    assert "| none | none |" in remedy and "| 2.000 ± 0.000 |" in remedy
    (per_run,) = [line for line in text.splitlines() if line.startswith(f"| {TASK} | plain | 2 | ")]
    cells = [cell.strip() for cell in per_run.strip("|").split("|")]
    names = [name for name, _, _ in diagnose.RULES]
    assert cells[3 + names.index("critic_loss")] == "6k"
    assert cells[3 + names.index("q_objective_0_max")] == "4k"  # 4500 steps, shown in thousands
    assert cells[3 + names.index("log_std_min")] == "8k"  # first below -10 at 8000 steps
    assert cells[3 + names.index("critic_grad_norm")] == "-"  # not logged
    assert cells[3 + len(names)] == "4k" and cells[5 + len(names)] == "-"  # Q_0 above 0.4 / 0.01 = 40 from 4500 steps
    assert cells[4 + len(names)] == "n/a"  # Q_0 passes 0.01 / 0.01 = 1, but that bound is hopper's
    remedy_run = [line for line in text.splitlines() if line.startswith(f"| {TASK} | remedy | 2 | ")][-1]  # per run
    assert remedy_run.strip("|").split("|")[3 + len(names)].strip() == "0k"  # Q_0 5 > 0.4 / (1 - 0.9) from step 500
    (plain_4,) = [line for line in text.splitlines() if line.startswith(f"| {TASK} | plain | 4 | ")]
    assert plain_4.strip("|").split("|")[3 + len(names)].strip() == "-"  # the same Q_0 under 40 at gamma 0.99
    assert "| q_objective_0_max > 0.4 / (1 - gamma) | mo-hopper-v5: q_objective_0_max > 0.01 / (1 - gamma) |" in text
    assert "| mo-hopper-v5: q_objective_0_max > 0.01 / (1 - gamma) | q_objective_1_max > 1 / (1 - gamma) |" in text
    for bad in ("1:100", "x=1", "1="):
        with pytest.raises(SystemExit, match=rf"--reward-bound takes \[TASK:\]OBJECTIVE=VALUE items.*{bad!r}"):
            diagnose.main([str(results), "-o", str(out), "--reward-bound", bad])
    assert (out / "diagnostics_plain.png").stat().st_size > 0 and (out / "diagnostics_remedy.png").exists()
    with pytest.raises(SystemExit, match=r"no exported run"):
        diagnose.main([str(tmp_path / "empty"), "-o", str(out)])


def test_probe_compares_the_checkpoints_q_with_the_evaluations_return(tmp_path):
    diagnose = load_script("diagnose_stability")
    results, logs = tmp_path / "runs", tmp_path / "logs"
    write_run(results / "plain" / "capql" / TASK / "seed_0", np.ones(20), [1e6] * 10)
    model = CAPQL("MultiInputPolicy", TASK, policy_kwargs=dict(net_arch=[16]), seed=0)
    checkpoints = logs / "plain" / "capql" / TASK / "seed_0" / "capql" / "run_1"
    checkpoints.mkdir(parents=True)
    model.save(checkpoints / "rl_model_3000_steps.zip")
    model.save(checkpoints / "rl_model_12000_steps.zip")  # no evaluation at this step: skipped
    out = tmp_path / "out"
    diagnose.main([str(results), "--logs", str(logs), "-o", str(out)])
    with open(out / "probe.csv") as handle:
        rows = list(csv.DictReader(handle))
    assert [(row["step"], float(row["w_1"])) for row in rows] == [("3000", w_1) for w_1 in WEIGHTS[:, 0]]
    import mo_gymnasium as mo_gym

    from sb3_morl import PreferenceConditionedWrapper
    from sb3_morl.common.policies import policy_actions

    env = PreferenceConditionedWrapper(mo_gym.make(TASK))
    start, _ = env.reset(seed=0)
    observation = {"observation": start["observation"][None].astype(np.float32), "weight": np.array([[0.5, 0.5]], np.float32)}
    with th.no_grad():
        actions = th.as_tensor(policy_actions(model.policy, observation))
        tensors = {key: th.as_tensor(value) for key, value in observation.items()}
        q = th.stack(model.critic(tensors, actions)).min(dim=0).values[0].numpy()
    assert float(rows[2]["q_0"]) == pytest.approx(q[0], rel=1e-5) and float(rows[2]["q_1"]) == pytest.approx(q[1], rel=1e-5)
    assert float(rows[2]["return_0"]) == 2.0
    text = (out / "screen.md").read_text()
    assert "## Over-estimation probe" in text
    (centre,) = [line for line in text.splitlines() if line.startswith("| plain | 0 | 0.5 |")]
    assert centre.endswith(" | - |") or centre.endswith(" | 3k |")  # an untrained critic: |Q - 2| > 100 or not
    assert f"{q[0]:.4g}, 2 |" in centre
    assert (out / "probe_plain.png").exists()


@pytest.mark.parametrize("critic_min", ["objective", "utility"])
def test_probe_takes_the_critics_minimum_as_the_model_trains_with_it(critic_min):
    diagnose = load_script("diagnose_stability")
    model = CAPQL("MultiInputPolicy", TASK, policy_kwargs=dict(net_arch=[16]), critic_min=critic_min, seed=0)
    q_values = diagnose.start_state_q(model, TASK, WEIGHTS)
    start, _ = diagnose.make_conditioned_env(TASK).reset(seed=0)
    observation = {"observation": np.repeat(start["observation"][None], len(WEIGHTS), axis=0), "weight": WEIGHTS}
    observation = {key: th.as_tensor(value, dtype=th.float32) for key, value in observation.items()}
    with th.no_grad():
        q1, q2 = model.critic(observation, model.actor(observation, deterministic=True))
    w = observation["weight"]
    utility_lower = th.where(((w * q1).sum(1) <= (w * q2).sum(1))[:, None], q1, q2)
    lower = th.minimum(q1, q2) if critic_min == "objective" else utility_lower
    np.testing.assert_allclose(q_values, lower.numpy(), rtol=1e-6)

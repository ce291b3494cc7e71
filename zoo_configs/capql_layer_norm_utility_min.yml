# rl-zoo3 hyperparameters of CAPQL, the zoo's default: zoo_configs/capql.yml links to this file.
# The paper's settings (zoo_configs/paper/capql.yml) plus a LayerNorm critic and the twin critics compared on the
# utility (critic_min 'utility': the minimum of w . Q over the twin critics, not one minimum per objective). With
# the paper's settings the critic diverges on mo-walker2d-v5; this configuration kept it bounded on every seed of
# walker2d and hopper at the paper's budget (issue 25: docs/guide/stability.md, benchmarks/results/paper-300k/RUN.md
# "The confirmation grid of layer_norm_utility_min").
# Run with: python benchmarks/train.py --algo capql --env mo-walker2d-v5 --seed 0
# (benchmarks/train.py registers the algorithm and the sb3_morl/* env ids and uses zoo_configs/<algo>.yml by default).
# MOEvalCallback evaluates the deterministic policy on the training task's 32-weight grid every eval_freq steps
# (HV reference point -100 per objective), undiscounted as the paper, with the discounted (gamma 0.99) front of the
# same episodes beside it, and writes evaluations.npz into the run folder.

sb3_morl/mo-hopper-2obj-v5: &capql-defaults
  n_timesteps: 300000
  policy: 'MultiInputPolicy'
  learning_starts: 10000
  batch_size: 256
  ent_coef: 0.2
  policy_kwargs: "dict(critic_layer_norm=True)"
  critic_min: 'utility'
  callback:
    - sb3_morl.common.callbacks.MOEvalCallback:
        eval_freq: 10000
        discounted_gamma: 0.99  # the discounted front too, as morl-baselines scores, from the same episodes

sb3_morl/mo-walker2d-v5: *capql-defaults
sb3_morl/mo-halfcheetah-v5: *capql-defaults
sb3_morl/mo-humanoid-v5: *capql-defaults
sb3_morl/mo-swimmer-v5: *capql-defaults
sb3_morl/mo-ant-2obj-v5: *capql-defaults
sb3_morl/mo-hopper-v5: *capql-defaults

# rl-zoo3 hyperparameters of CAPQL with a LayerNorm critic and the twin critics compared on the utility (issue 25):
# zoo_configs/capql_layer_norm.yml plus critic_min 'utility' (the minimum of w . Q over the twin critics, instead of one
# minimum per objective), the most stable configuration measured on mo-walker2d-v5 (docs/guide/stability.md,
# benchmarks/results/paper-300k/RUN.md "The confirmation grid of layer_norm_utility_min").
# Run with: python benchmarks/train.py --algo capql --env mo-walker2d-v5 --seed 0 \
#     -conf zoo_configs/capql_layer_norm_utility_min.yml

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

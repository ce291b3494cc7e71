# rl-zoo3 hyperparameters of HPR-CAPQL with a LayerNorm critic (issue 25): zoo_configs/paper/hpr_capql.yml (the paper's
# settings, see its comments) plus LayerNorm after each hidden Linear layer of the critics, which keeps the critic
# bounded where the paper's settings diverge on mo-walker2d-v5 (benchmarks/results/stability-100k/RUN.md).
# Run with: python benchmarks/train.py --algo hpr_capql --env mo-walker2d-v5 --seed 0 \
#     -conf zoo_configs/hpr_capql_layer_norm.yml

sb3_morl/mo-hopper-2obj-v5: &hpr-capql-defaults
  n_timesteps: 300000
  policy: 'MultiInputPolicy'
  learning_starts: 10000
  batch_size: 256
  ent_coef: 0.2
  policy_kwargs: "dict(critic_layer_norm=True)"
  replay_buffer_class: "__import__('sb3_morl').HPRBuffer"
  replay_buffer_kwargs:
    n_sampled_preference: 2
    strategy: 'neighbourhood'
    kappa: 20.0
  callback:
    - sb3_morl.common.callbacks.MOEvalCallback:
        eval_freq: 10000
        discounted_gamma: 0.99  # the discounted front too, as morl-baselines scores, from the same episodes

sb3_morl/mo-walker2d-v5: *hpr-capql-defaults
sb3_morl/mo-halfcheetah-v5: *hpr-capql-defaults
sb3_morl/mo-humanoid-v5: *hpr-capql-defaults
sb3_morl/mo-swimmer-v5: *hpr-capql-defaults
sb3_morl/mo-ant-2obj-v5: *hpr-capql-defaults
sb3_morl/mo-hopper-v5: *hpr-capql-defaults

!!python/object/apply:collections.OrderedDict
- - - batch_size
    - 128
  - - callback
    - - sb3_morl.common.callbacks.MOEvalCallback:
          discounted_gamma: 0.99
          eval_freq: 10000
  - - deterministic_rollouts
    - true
  - - ent_coef
    - 0.2
  - - learning_starts
    - 1000
  - - n_timesteps
    - 300000
  - - policy
    - MultiInputPolicy
  - - policy_kwargs
    - ortho_init: true
      use_sde: false

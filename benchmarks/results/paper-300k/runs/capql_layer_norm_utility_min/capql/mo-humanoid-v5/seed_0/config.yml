!!python/object/apply:collections.OrderedDict
- - - batch_size
    - 256
  - - callback
    - - sb3_morl.common.callbacks.MOEvalCallback:
          discounted_gamma: 0.99
          eval_freq: 10000
  - - critic_min
    - utility
  - - ent_coef
    - 0.2
  - - learning_starts
    - 10000
  - - n_timesteps
    - 300000
  - - policy
    - MultiInputPolicy
  - - policy_kwargs
    - dict(critic_layer_norm=True)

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
  - - replay_buffer_class
    - __import__('sb3_morl').HPRBuffer
  - - replay_buffer_kwargs
    - kappa: 20.0
      n_sampled_preference: 2
      strategy: neighbourhood

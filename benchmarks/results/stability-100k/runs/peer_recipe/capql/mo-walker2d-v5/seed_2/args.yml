!!python/object/apply:collections.OrderedDict
- - - algo
    - capql
  - - conf_file
    - /work/snap/zoo_configs/capql.yml
  - - device
    - auto
  - - env
    - sb3_morl/mo-walker2d-v5
  - - env_kwargs
    - min_weight: 0.29
      weight_resample: step
  - - eval_env_kwargs
    - null
  - - eval_episodes
    - 5
  - - eval_freq
    - -1
  - - gym_packages
    - []
  - - hyperparams
    - batch_size: 128
      callback:
      - sb3_morl.common.callbacks.MOEvalCallback:
          discounted_gamma: 0.99
          eval_freq: 10000
      deterministic_rollouts: true
      learning_starts: 1000
      policy_kwargs:
        ortho_init: true
        use_sde: false
  - - log_folder
    - /work/main/benchmarks/logs/stability-100k/peer_recipe
  - - log_interval
    - -1
  - - max_total_trials
    - null
  - - n_eval_envs
    - 1
  - - n_evaluations
    - null
  - - n_jobs
    - 1
  - - n_startup_trials
    - 10
  - - n_timesteps
    - 100000
  - - n_trials
    - 500
  - - no_optim_plots
    - false
  - - num_threads
    - 1
  - - optimization_log_path
    - null
  - - optimize_hyperparameters
    - false
  - - progress
    - false
  - - pruner
    - median
  - - sampler
    - tpe
  - - save_freq
    - 10000
  - - save_replay_buffer
    - false
  - - seed
    - 2
  - - storage
    - null
  - - study_name
    - null
  - - tensorboard_log
    - /work/main/benchmarks/logs/stability-100k/peer_recipe/capql/sb3_morl-mo-walker2d-v5_3/tb
  - - track
    - false
  - - trained_agent
    - ''
  - - trial_id
    - null
  - - truncate_last_trajectory
    - true
  - - uuid
    - false
  - - vec_env
    - dummy
  - - verbose
    - 1
  - - wandb_entity
    - null
  - - wandb_group
    - null
  - - wandb_project_name
    - sb3
  - - wandb_tags
    - []

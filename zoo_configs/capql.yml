# rl-zoo3 hyperparameters of CAPQL (Lu, Herman & Yu, ICLR 2023) on the six tasks of the HPR-CAPQL paper.
# Run with: python benchmarks/train.py --algo capql --env sb3_morl/mo-hopper-2obj-v5 --seed 0
# (benchmarks/train.py registers the algorithm, the sb3_morl/* env ids and uses this file by default).
# The keys are the preference-conditioned ids of sb3_morl.envs: PreferenceConditionedWrapper(mo_gym.make(task)).
# CAPQL's default buffer, MultiObjectiveReplayBuffer, is used (no replay_buffer_class).
# MOEvalCallback evaluates the deterministic policy on a fixed weight grid every eval_freq steps and writes
# evaluations.npz into the run folder (benchmarks/train.py sets log_path to it when the entry gives none).

sb3_morl/mo-hopper-2obj-v5: &capql-defaults
  n_timesteps: 300000
  policy: 'MultiInputPolicy'
  learning_starts: 10000
  batch_size: 256
  ent_coef: 0.2
  callback:
    - sb3_morl.common.callbacks.MOEvalCallback:
        eval_env: 'mo-hopper-2obj-v5'
        eval_freq: 10000
        ref_point: [-100, -100]

sb3_morl/mo-walker2d-v5:
  <<: *capql-defaults
  callback:
    - sb3_morl.common.callbacks.MOEvalCallback:
        eval_env: 'mo-walker2d-v5'
        eval_freq: 10000
        ref_point: [-100, -100]

sb3_morl/mo-halfcheetah-v5:
  <<: *capql-defaults
  callback:
    - sb3_morl.common.callbacks.MOEvalCallback:
        eval_env: 'mo-halfcheetah-v5'
        eval_freq: 10000
        ref_point: [-100, -100]

sb3_morl/mo-humanoid-v5:
  <<: *capql-defaults
  callback:
    - sb3_morl.common.callbacks.MOEvalCallback:
        eval_env: 'mo-humanoid-v5'
        eval_freq: 10000
        ref_point: [-100, -100]

sb3_morl/mo-swimmer-v5:
  <<: *capql-defaults
  callback:
    - sb3_morl.common.callbacks.MOEvalCallback:
        eval_env: 'mo-swimmer-v5'
        eval_freq: 10000
        ref_point: [-100, -100]

sb3_morl/mo-ant-2obj-v5:
  <<: *capql-defaults
  callback:
    - sb3_morl.common.callbacks.MOEvalCallback:
        eval_env: 'mo-ant-2obj-v5'
        eval_freq: 10000
        ref_point: [-100, -100]

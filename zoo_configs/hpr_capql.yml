# rl-zoo3 hyperparameters of HPR-CAPQL (CAPQL + Hindsight Preference Replay) on the six tasks of the paper.
# Run with: python benchmarks/train.py --algo hpr_capql --env sb3_morl/mo-hopper-2obj-v5 --seed 0
# (benchmarks/train.py registers the algorithm, the sb3_morl/* env ids and uses this file by default).
# Same as capql.yml but for the buffer: neighbourhood relabelling, w~ ~ Dir(kappa w), K = n_sampled_preference
# relabels per transition, i.e. a relabelled fraction rho = K / (K + 1) of each minibatch.
# rl-zoo3 evals the replay_buffer_class string in its own namespace, hence the __import__ form.
# MOEvalCallback evaluates the deterministic policy on a fixed weight grid every eval_freq steps and writes
# evaluations.npz into the run folder (benchmarks/train.py sets log_path to it when the entry gives none).

sb3_morl/mo-hopper-2obj-v5: &hpr-capql-defaults
  n_timesteps: 300000
  policy: 'MultiInputPolicy'
  learning_starts: 10000
  batch_size: 256
  ent_coef: 0.2
  replay_buffer_class: "__import__('sb3_morl').HPRBuffer"
  replay_buffer_kwargs:
    n_sampled_preference: 2
    strategy: 'neighbourhood'
    kappa: 20.0
  callback:
    - sb3_morl.common.callbacks.MOEvalCallback:
        eval_env: 'mo-hopper-2obj-v5'
        eval_freq: 10000
        ref_point: [-100, -100]

sb3_morl/mo-walker2d-v5:
  <<: *hpr-capql-defaults
  callback:
    - sb3_morl.common.callbacks.MOEvalCallback:
        eval_env: 'mo-walker2d-v5'
        eval_freq: 10000
        ref_point: [-100, -100]

sb3_morl/mo-halfcheetah-v5:
  <<: *hpr-capql-defaults
  callback:
    - sb3_morl.common.callbacks.MOEvalCallback:
        eval_env: 'mo-halfcheetah-v5'
        eval_freq: 10000
        ref_point: [-100, -100]

sb3_morl/mo-humanoid-v5:
  <<: *hpr-capql-defaults
  callback:
    - sb3_morl.common.callbacks.MOEvalCallback:
        eval_env: 'mo-humanoid-v5'
        eval_freq: 10000
        ref_point: [-100, -100]

sb3_morl/mo-swimmer-v5:
  <<: *hpr-capql-defaults
  callback:
    - sb3_morl.common.callbacks.MOEvalCallback:
        eval_env: 'mo-swimmer-v5'
        eval_freq: 10000
        ref_point: [-100, -100]

sb3_morl/mo-ant-2obj-v5:
  <<: *hpr-capql-defaults
  callback:
    - sb3_morl.common.callbacks.MOEvalCallback:
        eval_env: 'mo-ant-2obj-v5'
        eval_freq: 10000
        ref_point: [-100, -100]

# rl-zoo3 hyperparameters of HPR-CAPQL with the HPR-CAPQL paper's settings, on its six tasks and 3-objective
# mo-hopper-v5: what zoo_configs/hpr_capql.yml gave before the stable default (issue 25; the paper-setting
# runs of benchmarks/results/ used them).
# CAPQL (Lu, Herman & Yu, ICLR 2023): vector critic Q(s, a, w), one output per objective.
# Hindsight Preference Replay: neighbourhood relabelling w~ ~ Dir(kappa w), K = n_sampled_preference relabels per
# transition, i.e. a relabelled fraction rho = K / (K + 1) of each minibatch (the paper's settings).
# Run with: python benchmarks/train.py --algo hpr_capql --env mo-hopper-2obj-v5 --seed 0 \
#     -conf zoo_configs/paper/hpr_capql.yml
# (or benchmarks/suite.py --algos hpr_capql --conf-dir zoo_configs/paper).
# MOEvalCallback evaluates the deterministic policy on the training task's 32-weight grid every eval_freq steps
# (HV reference point -100 per objective), undiscounted as the paper, with the discounted (gamma 0.99) front of the
# same episodes beside it, and writes evaluations.npz into the run folder.
# rl-zoo3 evals the replay_buffer_class string in its own namespace, hence the __import__ form.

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
        eval_freq: 10000
        discounted_gamma: 0.99  # the discounted front too, as morl-baselines scores, from the same episodes

sb3_morl/mo-walker2d-v5: *hpr-capql-defaults
sb3_morl/mo-halfcheetah-v5: *hpr-capql-defaults
sb3_morl/mo-humanoid-v5: *hpr-capql-defaults
sb3_morl/mo-swimmer-v5: *hpr-capql-defaults
sb3_morl/mo-ant-2obj-v5: *hpr-capql-defaults
sb3_morl/mo-hopper-v5: *hpr-capql-defaults

"""
rl-zoo3's ``train`` for preference-conditioned runs: ``sb3_morl.zoo.train`` (its flags: ``--help``; docs/guide/zoo.md).

    python benchmarks/train.py --algo hpr_capql --env sb3_morl/mo-hopper-2obj-v5 --seed 0 -f logs -tb tb
"""

from sb3_morl.zoo.train import main

if __name__ == "__main__":
    main()

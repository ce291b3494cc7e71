"""
rl-zoo3's ``enjoy`` for preference-conditioned runs: ``sb3_morl.zoo.enjoy`` (its flags: ``--help``; docs/guide/zoo.md).

    python benchmarks/enjoy.py --algo hpr_capql --env mo-hopper-2obj-v5 -f logs --exp-id 2 --weights-grid 5 --record
"""

from sb3_morl.zoo.enjoy import main

if __name__ == "__main__":
    main()

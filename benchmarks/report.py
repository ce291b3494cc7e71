"""
Tables and figures of benchmark runs: ``sb3_morl.zoo.report`` (its flags: ``--help``; docs/guide/zoo.md).

    python benchmarks/report.py benchmarks/results/paper-300k   # the paper's Table 2 from the committed runs
"""

from sb3_morl.zoo.report import main

if __name__ == "__main__":
    main()

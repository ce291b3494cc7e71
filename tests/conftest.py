import os

import torch as th

# One torch thread per test process: the suite runs on 2 cores and small nets gain nothing from more.
th.set_num_threads(1)
os.environ.setdefault("MUJOCO_GL", "egl")

"""Model-based RL with a CVAE world model, and its baselines, through one loop.

    python sota_scripts/cvae_mbpo.py                      # CVAE-MBPO, InvertedPendulum, 150 steps
    python sota_scripts/cvae_mbpo.py algorithm=mbpo task=hopper seed=1
    python sota_scripts/cvae_mbpo.py -m seed=0,1,2 hydra/launcher=local resume=auto

The pipeline lives in the package (:mod:`torchrl_cvae.pipeline.train`); this script, the console
script ``torchrl-cvae-train`` and ``python -m torchrl_cvae.pipeline`` are the same command.
"""

from torchrl_cvae.pipeline.train import main

if __name__ == "__main__":
    main()

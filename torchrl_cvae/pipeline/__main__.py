"""``python -m torchrl_cvae.pipeline``: the training command (:func:`.train.main`)."""

from torchrl_cvae.pipeline.train import main

main()

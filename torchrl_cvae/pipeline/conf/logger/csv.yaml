# @package logger
backend: csv                  # one row per evaluation in <run_dir>/metrics.csv
project: torchrl_cvae
mode: offline                 # wandb only: online | offline

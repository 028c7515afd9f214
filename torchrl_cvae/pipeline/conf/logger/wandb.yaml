# @package logger
backend: wandb                # Weights & Biases (plus the CSV file); `logger.mode=online` to sync
project: torchrl_cvae
mode: offline

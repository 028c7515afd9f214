"""Environments: the CVAE world model as a TorchRL env, and the paper's tasks."""

"""Experiments: the paper's simulation study and hyperparameter sweeps on a batched engine."""

"""Evaluation of trained policies: trial records (trials.jsonl) and the paper's metrics over them."""

"""Evaluation, benchmarks and (later) the whole study: the jobs a user runs."""

"""Reproduction of the paper's experiments: ``forestnav reproduce table1|table2|table3|all``."""

from forestnav.reproduce.runner import EXPERIMENTS, reproduce

__all__ = ["EXPERIMENTS", "reproduce"]

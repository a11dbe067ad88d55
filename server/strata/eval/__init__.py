"""The accuracy harness: score a scene bundle against the procedural ground truth from many cameras."""

from .harness import EvalConfig, evaluate_folder

__all__ = ["EvalConfig", "evaluate_folder"]

"""The one error type of the pipeline stages: a bad input or config, naming the field that is wrong."""

from __future__ import annotations


class StageError(ValueError):
    def __init__(self, field: str, message: str):
        super().__init__(f"{field}: {message}")
        self.field = field


class ObjectError(StageError):
    """The objects stage's StageError (its config and its completion slot)."""

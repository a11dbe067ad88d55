"""The one error type every bundle reader and writer raises on bad input."""

from __future__ import annotations


class BundleFormatError(ValueError):
    """A file or manifest is malformed; ``field`` names what is wrong.

    ``field`` is a dotted path into the thing being read, e.g. ``header.version``
    for an SPZ header or ``layers[2].file`` for a manifest, so a person (or an
    HTTP error body) can point at the exact culprit.
    """

    def __init__(self, fmt: str, field: str, message: str) -> None:
        super().__init__(f"{fmt}: {field}: {message}")
        self.format = fmt
        self.field = field
        self.reason = message

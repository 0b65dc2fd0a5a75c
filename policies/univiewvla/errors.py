"""The exceptions of the UniviewVLA model core; each message says what was wrong and what to do."""

from __future__ import annotations

from occbench.errors import OccbenchError


class UniviewVLAError(OccbenchError, ValueError):
    """Input the UniviewVLA model core cannot work with."""


class TokenizerRangeError(UniviewVLAError):
    """An action chunk outside what a fitted FAST tokenizer can encode exactly."""


class TokenizerNotFitted(UniviewVLAError):
    """A tokenizer or vocabulary used before ``fit`` (or ``load``)."""


class DecodeError(UniviewVLAError):
    """A token sequence that does not decode to the requested shape."""


class AuxViewError(UniviewVLAError):
    """A camera name that is not a known or candidate auxiliary view."""


class CheckpointError(UniviewVLAError):
    """A checkpoint folder that is missing files or does not match its config."""

"""Keep robosuite's import-time chatter (private-macro and optional-robot notices) off the console.

A filter on robosuite's logger, installed before robosuite is imported, lets its
warnings about real problems (level ERROR and above) through.
"""

from __future__ import annotations

import logging

ROBOSUITE_LOGGER = "robosuite_logs"


def _errors_only(record: logging.LogRecord) -> bool:
    return record.levelno >= logging.ERROR


def quiet_robosuite() -> None:
    """Drop robosuite's INFO and WARNING records (idempotent)."""
    logger = logging.getLogger(ROBOSUITE_LOGGER)
    if _errors_only not in logger.filters:
        logger.addFilter(_errors_only)


def quiet_datasets() -> None:
    """No progress bars from Hugging Face ``datasets`` (LeRobot's storage), and no note about it.

    Read when ``datasets`` is imported: call this before.
    """
    import os
    import warnings

    os.environ.setdefault("HF_DATASETS_DISABLE_PROGRESS_BARS", "1")
    warnings.filterwarnings("ignore", message="Cannot enable progress bars")


def quiet_libav() -> None:
    """Keep FFmpeg's notes (libx264's statistics, muxer passes) off the terminal."""
    import av.logging

    av.logging.set_libav_level(av.logging.ERROR)

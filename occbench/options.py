"""Command-line options made from config dataclasses, so each default is declared once.

A command's settings live in a frozen dataclass (``CollectConfig``, ``ReplayConfig``,
``TrainConfig``, ``ScoreConfig``...). ``add_options`` turns its fields into argparse
options: the flag is the field's name with dashes, the type and default are the
field's, the help is the field's line in the class docstring's ``Attributes:``
section, and ``--help`` prints every default. ``from_options`` builds the dataclass
back from the parsed namespace. A field's ``metadata`` may refine its option:

- ``flag``: another option name (``"--device-arg"`` for ``device_options``);
- ``positional``: a positional argument instead of an option (``nargs``: argparse's,
  for a ``tuple[str, ...]`` positional: ``"+"`` or ``"*"``);
- ``choices``, ``metavar``: as in argparse;
- ``parse``: a function from the command-line string to the field's value;
- ``cli``: False to leave the field off the command line.

Types understood: ``str``, ``int``, ``float``, ``Path`` (each optionally ``| None``),
``bool`` (a switch; ``bool | None``: ``--x/--no-x``), ``tuple[str, ...]`` (comma
separated), ``tuple[Path, ...]`` (the option repeated) and ``dict[str, str]``
(``KEY=VALUE``, repeated).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import re
import types
import typing
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from occbench import plugins
from occbench.errors import OptionError


def check_range(
    flag: str, value: float | None, low: float, high: float, *, optional: bool = False
) -> None:
    """Refuse ``value`` outside ``[low, high]`` (or not finite) with a line naming ``flag``."""
    if value is None and optional:
        return
    if value is None or not math.isfinite(value) or not low <= value <= high:
        raise OptionError(f"{flag} must be between {low:g} and {high:g}, got {value}")


def check_unique(flag: str, values: Sequence[str]) -> None:
    """Refuse a list option that names one item twice (its work would be done twice)."""
    twice = sorted({v for v in values if list(values).count(v) > 1})
    if twice:
        raise OptionError(f"{flag} names {', '.join(twice)} more than once")


def check_seed(flag: str, seed: int) -> None:
    """Refuse a seed that is not a whole number from 0 to ``MAX_SEED``."""
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= MAX_SEED:
        raise OptionError(f"{flag} must be a whole number from 0 to {MAX_SEED}, got {seed}")


MAX_SEED = 2**31 - 1
"""The largest seed a command takes (episode i of a run is seeded seed + i)."""


def check_out(flag: str, out: Path, *, resume: bool, marker: str | None = None) -> None:
    """Refuse an output folder that is a file or cannot be written, or a resume of nothing.

    ``marker``: the file that a folder to resume must hold.
    """
    import os

    out = Path(out)
    system = next((d for d in SYSTEM_FOLDERS if out.absolute().is_relative_to(d)), None)
    if system is not None:
        raise OptionError(f"{flag} {out} is under {system}, a system folder, not a place for files")
    long = next((part for part in out.parts if len(os.fsencode(part)) > MAX_NAME), None)
    if long is not None:
        raise OptionError(f"{flag}: a name in it is {len(long)} characters; at most {MAX_NAME}")
    if out.exists() and not out.is_dir():
        raise OptionError(f"{flag} {out} is a file, not a folder")
    if resume and (not out.is_dir() or (marker is not None and not (out / marker).exists())):
        raise OptionError(f"--resume: {out} holds nothing to resume; run without --resume")
    probe = out
    while not probe.exists():
        probe = probe.parent
    if not probe.is_dir():
        raise OptionError(f"{flag} {out}: {probe} is a file, not a folder")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise OptionError(f"{flag} {out}: {probe} is not writable")


SYSTEM_FOLDERS = (Path("/proc"), Path("/sys"))
"""The kernel's pseudo-file systems, where no output of occbench belongs (/dev/shm is fine)."""
MAX_NAME = 255
"""The longest file or folder name (in bytes) a Linux file system takes."""


def path_option(text: str) -> Path:
    """Option text as a ``Path``, refusing the empty string (``Path("")`` is ``.``)."""
    if not text:
        raise argparse.ArgumentTypeError("an empty path; name a folder")
    return Path(text)


def field_docs(cls: type) -> dict[str, str]:
    """``{field: help}`` from the ``Attributes:`` section of a dataclass's docstring."""
    doc = cls.__doc__ or ""
    if "Attributes:" not in doc:
        return {}
    body = doc.split("Attributes:", 1)[1]
    docs: dict[str, str] = {}
    current = None
    for line in body.splitlines():
        m = re.match(r"^\s{4,8}(\w+):\s*(.*)$", line)
        if m and (current is None or len(line) - len(line.lstrip()) <= 8):
            current = m.group(1)
            docs[current] = m.group(2).strip()
        elif current and line.strip():
            docs[current] += " " + line.strip()
        elif not line.strip() and docs:
            current = None
    return {k: v.replace("``", "").replace("%", "%%") for k, v in docs.items()}


class DefaultsFormatter(argparse.HelpFormatter):
    """Help that ends each option with its default (when it has one worth saying)."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        default = action.default
        if (
            "%(default)" in text
            or action.required
            or default is None
            or default is False
            or default in ("", [], ())
            or default == argparse.SUPPRESS
            or isinstance(action, argparse._HelpAction)
        ):
            return text
        return f"{text} (default: %(default)s)"


def _unwrap_optional(tp: Any) -> tuple[Any, bool]:
    """``(T, True)`` for ``T | None``, ``(T, False)`` otherwise."""
    if isinstance(tp, types.UnionType) or typing.get_origin(tp) is typing.Union:
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if len(args) == 1:
            return args[0], True
    return tp, False


def _flag(f: dataclasses.Field) -> str:
    return f.metadata.get("flag", "--" + f.name.replace("_", "-"))


def add_options(parser: argparse.ArgumentParser, cls: type, exclude: Sequence[str] = ()) -> None:
    """Add one option (or positional argument) per field of dataclass ``cls``."""
    hints = typing.get_type_hints(cls)
    docs = field_docs(cls)
    for f in dataclasses.fields(cls):
        if f.name in exclude or not f.metadata.get("cli", True):
            continue
        tp, optional = _unwrap_optional(hints[f.name])
        default = f.default
        if default is dataclasses.MISSING and f.default_factory is not dataclasses.MISSING:
            default = f.default_factory()
        required = default is dataclasses.MISSING
        kw: dict[str, Any] = {"help": docs.get(f.name, f.name.replace("_", " "))}
        for key in ("choices", "metavar", "const"):
            if key in f.metadata:
                kw[key] = f.metadata[key]
        if "const" in kw:
            kw["nargs"] = "?"
        origin = typing.get_origin(tp)
        if tp is bool:
            kw["action"] = argparse.BooleanOptionalAction if optional else "store_true"
        elif origin is dict:
            kw.update(action="append", metavar=kw.get("metavar", "KEY=VALUE"))
        elif origin is tuple and typing.get_args(tp)[0] is Path:
            kw["action"] = "append"
        elif "parse" in f.metadata or "const" in f.metadata or origin is tuple:
            kw["type"] = str
        else:
            kw["type"] = path_option if tp is Path else tp
        if f.metadata.get("positional"):
            if "nargs" in f.metadata:
                kw["nargs"] = f.metadata["nargs"]
                kw.pop("action", None)
                if not required:
                    kw["default"] = list(default)
            elif not required:
                kw["nargs"] = "?"
                kw["default"] = _shown(default)
            parser.add_argument(f.name, **kw)
            continue
        if required:
            kw["required"] = True
        else:
            kw["default"] = None if kw.get("action") == "append" else _shown(default)
        parser.add_argument(_flag(f), dest=f.name, **kw)


def _shown(default: Any) -> Any:
    """A default as the command line writes it (what ``--help`` prints and parsing reads)."""
    if isinstance(default, tuple):
        return ",".join(str(d) for d in default)
    if isinstance(default, dict):
        return None
    return default


def from_options(cls: type, args: argparse.Namespace, **overrides: Any) -> Any:
    """The dataclass ``cls`` from parsed options (``overrides`` win over them)."""
    hints = typing.get_type_hints(cls)
    values: dict[str, Any] = {}
    for f in dataclasses.fields(cls):
        if f.name in overrides or not hasattr(args, f.name):
            continue
        raw = getattr(args, f.name)
        tp, optional = _unwrap_optional(hints[f.name])
        origin = typing.get_origin(tp)
        parse: Callable[[str], Any] | None = f.metadata.get("parse")
        if raw is None:
            if origin is dict:
                values[f.name] = {}
            elif origin is tuple and typing.get_args(tp)[0] is Path and not optional:
                values[f.name] = ()
            else:
                values[f.name] = None
        elif parse is not None:
            values[f.name] = parse(raw)
        elif origin is dict:
            values[f.name] = plugins.parse_options(raw, _flag(f), OptionError)
        elif origin is tuple:
            item = typing.get_args(tp)[0]
            parts = raw if isinstance(raw, list) else [p for p in str(raw).split(",") if p]
            values[f.name] = tuple(item(p) for p in parts)
        elif tp is Path:
            values[f.name] = Path(raw)
        else:
            values[f.name] = raw
    return cls(**{**values, **overrides})

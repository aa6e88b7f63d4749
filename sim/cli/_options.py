"""Command-line options generated from frozen dataclass configs, so the CLI never drifts.

:func:`add_config_options` adds one option per field of a config class (and of the configs
nested in it, under a prefix), with the field's docstring as its help and its default shown;
:func:`config_from_args` builds the config back from the parsed options. Types map as follows:

- ``bool``: ``--name`` / ``--no-name``;
- ``int``, ``float``, ``str``: one value; a ``str`` field listed in ``choices`` is one of them;
- ``X | None``: one value, or ``none``;
- ``tuple[X, ...]``: comma-separated values (``--hidden 8,4``);
- a nested config: its own fields under ``--<field>-``; ``Config | None`` adds ``--no-<field>``;
- angles (fields whose docstring gives their unit as ``, rad``) are given in degrees at the CLI
  and stored in radians, as everywhere inside the code.

>>> import argparse
>>> from sim.control import PursuitConfig
>>> parser = argparse.ArgumentParser()
>>> add_config_options(parser, PursuitConfig)
>>> config_from_args(parser.parse_args(["--cruise-speed", "0.8"]), PursuitConfig).cruise_speed
0.8
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import inspect
import itertools
import math
import re
import textwrap
import types
import typing
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from learch.errors import InputError

__all__ = [
    "add_config_options",
    "add_truth_options",
    "config_from_args",
    "field_docs",
    "truth_from_args",
]

_DEST = "config:"
_RAD = re.compile(r",\s*rad\b")


def field_docs(cls: type, first_line: bool = True) -> dict[str, str]:
    """The docstrings written under the fields of a dataclass (and its bases), by field name."""
    docs: dict[str, str] = {}
    for klass in reversed(cls.__mro__):
        if dataclasses.is_dataclass(klass):
            docs.update(_own_field_docs(klass, first_line))
    return docs


def _own_field_docs(cls: type, first_line: bool) -> dict[str, str]:
    try:
        tree = ast.parse(textwrap.dedent(inspect.getsource(cls)))
    except (OSError, TypeError):  # a class without source (defined in an interactive session)
        return {}
    body = tree.body[0].body
    docs: dict[str, str] = {}
    for node, after in itertools.pairwise(body):
        if (
            isinstance(node, ast.AnnAssign)
            and isinstance(node.target, ast.Name)
            and isinstance(after, ast.Expr)
            and isinstance(after.value, ast.Constant)
            and isinstance(after.value.value, str)
        ):
            text = after.value.value.strip()
            text = text.splitlines()[0] if first_line else " ".join(text.split())
            docs[node.target.id] = re.sub(r"(:\w+:)?`+([^`]+)`+", r"\2", text)
    return docs


def _unwrap(hint: Any) -> tuple[Any, bool]:
    """``(X, True)`` for ``X | None``, else ``(hint, False)``."""
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(hint) if a is not type(None)]
        if len(args) == 1 and len(typing.get_args(hint)) == 2:
            return args[0], True
    return hint, False


def _scalar(kind: type, flag: str, optional: bool, degrees: bool) -> Callable[[str], Any]:
    def parse(text: str) -> Any:
        if optional and text.strip().lower() == "none":
            return None
        try:
            value = kind(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"{flag} takes a {kind.__name__}, got {text!r}"
            ) from None
        return math.radians(value) if degrees else value

    return parse


def _sequence(kind: type, flag: str) -> Callable[[str], tuple]:
    def parse(text: str) -> tuple:
        try:
            return tuple(kind(t) for t in text.split(",") if t.strip())
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"{flag} takes {kind.__name__} values separated by commas, got {text!r}"
            ) from None

    return parse


def _shown(value: Any, degrees: bool) -> str:
    if isinstance(value, tuple):
        return ",".join(str(v) for v in value)
    if degrees and isinstance(value, float):
        return f"{math.degrees(value):g} deg"
    return str(value)


def add_config_options(
    parser: argparse.ArgumentParser,
    cls: type,
    *,
    title: str | None = None,
    choices: Mapping[str, tuple[str, ...]] | None = None,
    skip: tuple[str, ...] = (),
    prefixes: Mapping[str, str] | None = None,
    required: tuple[str, ...] = (),
    _path: str = "",
    _flag: str = "",
    _group: Any = None,
    _defaults: Any = None,
) -> None:
    """Add one option per field of the dataclass ``cls`` (recursing into nested configs).

    Parameters
    ----------
    parser : argparse.ArgumentParser
    cls : dataclass type
        ``cls()`` must run: its values are the defaults shown; every option left out keeps the
        value of the config it is applied to (:func:`config_from_args`).
    title : str, optional
        Heading of the option group in ``--help``.
    choices : mapping, optional
        Allowed values of ``str`` fields, by dotted field name (``"mlp.activation"``).
    skip : tuple of str
        Dotted field names that get no option.
    prefixes : mapping, optional
        The flag prefix of a nested config, by dotted field name (default: the field's name);
        ``""`` puts its fields at the top level (``--hidden`` for ``mlp.hidden``).
    required : tuple of str
        Dotted field names whose option must be given.
    """
    choices, prefixes = dict(choices or {}), dict(prefixes or {})
    group = _group or parser.add_argument_group(title or f"settings ({cls.__name__} fields)")
    defaults = cls() if _defaults is None else _defaults
    hints = typing.get_type_hints(cls)
    docs = field_docs(cls, first_line=False)
    for field in dataclasses.fields(cls):
        path = f"{_path}{field.name}"
        if path in skip:
            continue
        hint, optional = _unwrap(hints[field.name])
        default = getattr(defaults, field.name)
        name = field.name.replace("_", "-")
        doc = docs.get(field.name, "")
        if dataclasses.is_dataclass(hint):
            prefix = prefixes.get(path, name)
            sub_flag = f"{_flag}{prefix}-" if prefix else _flag
            if optional:
                group.add_argument(
                    f"--no-{_flag}{name}",
                    dest=f"{_DEST}{path}",
                    action="store_const",
                    const=None,
                    default=argparse.SUPPRESS,
                    help=f"none: {doc.splitlines()[0] if doc else name}",
                )
            add_config_options(
                parser, hint, choices=choices, skip=skip, prefixes=prefixes, required=required,
                _path=f"{path}.", _flag=sub_flag, _group=group,
                _defaults=default if default is not None else hint(),
            )  # fmt: skip
            continue
        flag = f"--{_flag}{name}"
        degrees = bool(_RAD.search(doc)) and hint is float
        text = doc.split(". ")[0].rstrip(".")
        if degrees:
            text = _RAD.sub(", degrees", text)
        shown = "required" if path in required else f"default: {_shown(default, degrees)}"
        common = {"dest": f"{_DEST}{path}", "help": f"{text} ({shown})".replace("%", "%%")}
        if path not in required:
            common["default"] = argparse.SUPPRESS
        else:
            common["required"] = True
        if hint is bool:
            group.add_argument(flag, action=argparse.BooleanOptionalAction, **common)
        elif typing.get_origin(hint) is tuple:
            kind = typing.get_args(hint)[0]
            group.add_argument(flag, type=_sequence(kind, flag), metavar="A,B", **common)
        elif path in choices:
            group.add_argument(flag, choices=choices[path], **common)
        elif hint in (int, float, str):
            metavar = f"{hint.__name__.upper()}{'|none' if optional else ''}"
            parse = _scalar(hint, flag, optional, degrees)
            group.add_argument(flag, type=parse, metavar=metavar, **common)
        else:
            raise TypeError(f"{cls.__name__}.{field.name}: no option for type {hint!r}")


def _changes(args: argparse.Namespace) -> dict[str, Any]:
    return {k[len(_DEST) :]: v for k, v in vars(args).items() if k.startswith(_DEST)}


def _build(cls: type, base: Any, changes: dict[str, Any], path: str) -> Any:
    own: dict[str, Any] = {}
    for field in dataclasses.fields(cls):
        key = f"{path}{field.name}"
        hint, _ = _unwrap(typing.get_type_hints(cls)[field.name])
        if key in changes and (changes[key] is None or not dataclasses.is_dataclass(hint)):
            own[field.name] = changes[key]
        elif dataclasses.is_dataclass(hint) and any(k.startswith(f"{key}.") for k in changes):
            inner = getattr(base, field.name)
            if inner is None:
                inner = hint()
            own[field.name] = _build(hint, inner, changes, f"{key}.")
    return dataclasses.replace(base, **own) if own else base


def config_from_args(args: argparse.Namespace, cls: type, base: Any = None) -> Any:
    """The config ``cls`` with every option given in ``args`` applied over ``base``.

    ``base`` defaults to ``cls()``. A bad value is reported by the config's own checks, as an
    :class:`learch.errors.InputError` naming the field.
    """
    try:
        base = cls() if base is None else base
    except TypeError as exc:
        raise InputError(f"{cls.__name__}: {exc}") from None
    return _build(cls, base, _changes(args), "")


def add_truth_options(parser: argparse.ArgumentParser) -> None:
    """Add ``--truth`` and ``--calibration``: which hidden true cost, from which calibration."""
    from learch.names import TRUTHS

    parser.add_argument(
        "--truth",
        choices=TRUTHS,
        default="calibrated",
        help="hidden true cost: calibrated from the robot's calibration (with -footprint: "
        "hazards grown by the robot's footprint; -fine: rocks' solids and crawling through "
        "vegetation), or the hand-set formula of earlier results (calibrated)",
    )
    parser.add_argument(
        "--calibration",
        type=Path,
        default=None,
        metavar="C.json",
        help="the robot's calibration behind the calibrated truth (the bundled one)",
    )


def truth_from_args(args: argparse.Namespace) -> Any:
    """The true cost chosen by :func:`add_truth_options`' options (its calibration checked)."""
    from learch.terrain.truecost import truth_named

    calibration = None if args.calibration is None else str(args.calibration)
    return truth_named(args.truth, calibration)

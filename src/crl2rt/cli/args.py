"""Argument helpers shared by the ``crl2rt`` commands: ``--set``, positive numbers, lists.

Each refusal is an ``argparse.ArgumentTypeError``: argparse prints ``error:`` with the bad value
and what is valid, and exits 2. (Missing optional dependencies: ``crl2rt.extras``.)
"""

from __future__ import annotations

import argparse
import math
from typing import Any

import yaml

from crl2rt.errors import Crl2rtError


def set_pair(text: str) -> str:
    """argparse type of ``--set``: checks KEY=VALUE (the value YAML) and returns ``text`` as given."""
    key, sep, value = text.partition("=")
    if not sep or not key.strip():
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE (e.g. sim.integrator=radau), got {text!r}")
    try:
        yaml.safe_load(value)
    except yaml.YAMLError:
        raise argparse.ArgumentTypeError(f"{key}: {value!r} is not a YAML value") from None
    return text


def add_set_option(parser: argparse.ArgumentParser, help: str | None = None) -> None:
    """The one ``--set KEY=VALUE`` option (repeatable, checked by :func:`set_pair`)."""
    parser.add_argument("--set", action="append", type=set_pair, default=[], metavar="KEY=VALUE",
                        help=help or "override a config value, e.g. --set sim.integrator=radau")


def overrides(pairs: list[str]) -> dict[str, Any]:
    """``--set`` values as dotted-key overrides for ``load_config``, the values read as YAML."""
    out = {}
    for pair in pairs:
        try:
            key, _, value = set_pair(pair).partition("=")
        except argparse.ArgumentTypeError as exc:  # a parser that did not use set_pair
            raise Crl2rtError(f"--set: {exc}") from None
        out[key.strip()] = yaml.safe_load(value)
    return out


def positive(kind: type):
    """argparse type: a number > 0 of ``kind``; an int may be written 20000, 20_000 or 2e4."""
    noun = "a positive integer" if kind is int else "a positive number"

    def parse(text: str):
        try:
            value = kind(text)
        except ValueError:
            value = _integral(text) if kind is int else None
        if value is None or not value > 0 or (kind is float and not math.isfinite(value)):
            raise argparse.ArgumentTypeError(f"expected {noun}, got {text!r}")
        return value
    return parse


def _integral(text: str) -> int | None:
    """``text`` as an int when it is a float of integer value (1e5, 2000.0), else None."""
    try:
        value = float(text)
    except ValueError:
        return None
    return int(value) if math.isfinite(value) and value.is_integer() else None


def choices_list(valid: tuple[str, ...]):
    """argparse type: a comma-separated, non-empty subset of ``valid``."""
    def parse(text: str) -> list[str]:
        items = [t.strip() for t in text.split(",") if t.strip()]
        bad = [t for t in items if t not in valid]
        if bad or not items:
            raise argparse.ArgumentTypeError(f"unknown {bad or text!r}; valid: {', '.join(valid)}")
        return items
    return parse

"""Per-target command-line flags: each compiler's ``Options`` dataclass declares them.

Every field of a target's options becomes ``--field-name`` (``metadata={"flag": ...}`` renames it,
``metadata={"help": ...}`` or the class docstring's ``Attributes:`` entry explains it), typed from its
annotation: booleans are ``--x/--no-x``, three-number tuples are ``x,y,z`` vectors, numbers and strings
parse as such, anything else as JSON. ``wfab compile --target T --help`` lists that target's flags.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import re
from collections.abc import Callable

SKIP = frozenset({"force"})  # flags the compile command owns itself


def parse_vector(text: str, count: int = 3) -> tuple[float, ...]:
    """``"x,y,z"`` -> three floats (mm)."""
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        values = ()
    if len(values) != count:
        raise argparse.ArgumentTypeError(f"expected {count} comma-separated numbers, got {text!r}")
    return values


def parse_json_or_text(text: str):
    """A JSON value, or the text itself when it is not JSON."""
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text


def field_help(options_class: type) -> dict[str, str]:
    """``{field: text}`` from the ``Attributes:`` section of the class docstrings (own class first)."""
    helps: dict[str, str] = {}
    for cls in reversed(options_class.__mro__):
        doc = (cls.__doc__ or "").split("Attributes:", 1)
        if len(doc) < 2:
            continue
        current = None
        for line in doc[1].splitlines():
            match = re.match(r"^\s{4,8}(\w+): (.*)$", line)
            if match:
                current = match.group(1)
                helps[current] = match.group(2).strip()
            elif current and line.strip():
                helps[current] += " " + line.strip()
    return helps


def _converter(annotation: str) -> Callable | None:
    text = str(annotation).replace(" ", "")
    if text.startswith("tuple[float"):
        return parse_vector
    if text.startswith("bool"):
        return None
    for name, convert in (("int", int), ("float", float), ("str", str)):
        if text == name or text.startswith(f"{name}|"):
            return convert
    return parse_json_or_text


def add_target_flags(parser: argparse.ArgumentParser, options_class: type, title: str) -> None:
    """Add one flag per field of ``options_class`` to ``parser`` (dest = the field name)."""
    group = parser.add_argument_group(f"{title} options")
    helps = field_help(options_class)
    for field in dataclasses.fields(options_class):
        if field.name in SKIP:
            continue
        flag = field.metadata.get("flag", "--" + field.name.replace("_", "-"))
        text = field.metadata.get("help", helps.get(field.name, ""))
        convert = _converter(field.type)
        if convert is None:
            group.add_argument(flag, dest=f"opt_{field.name}", action=argparse.BooleanOptionalAction,
                               default=None, help=text)
        else:
            group.add_argument(flag, dest=f"opt_{field.name}", type=convert, default=None, help=text,
                               metavar=field.name.upper())


def target_options(args: argparse.Namespace) -> dict:
    """The options the user gave on the command line (flags, then ``--set KEY=VALUE``)."""
    options = {name[4:]: value for name, value in vars(args).items() if name.startswith("opt_") and value is not None}
    for item in getattr(args, "set", []):
        key, _, value = item.partition("=")
        options[key.replace("-", "_")] = parse_json_or_text(value)
    return options


def target_in(argv: list[str]) -> str | None:
    """The value of ``--target`` in a compile command line, if any."""
    for index, item in enumerate(argv):
        if item == "--target" and index + 1 < len(argv):
            return argv[index + 1]
        if item.startswith("--target="):
            return item.split("=", 1)[1]
    return None

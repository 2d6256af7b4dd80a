"""Entry points: draccus configs and ``main()``s; each holds no logic a test cannot reach through a function."""

from __future__ import annotations

from typing import TypeVar

import draccus
from draccus.utils import ParsingError

T = TypeVar("T")


def parse_config(config_class: type[T], argv: list[str] | None) -> T:
    """``draccus.parse``, but a config's own ``ValueError`` (a bad value, named) surfaces as itself instead of
    draccus's generic "Couldn't instantiate class" wrapper."""
    try:
        return draccus.parse(config_class, args=argv)
    except ParsingError as error:
        if isinstance(error.__cause__, ValueError):
            raise error.__cause__ from None
        raise

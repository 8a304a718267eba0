"""The sub-command registry: each ``biped_mj.cli`` module registers its commands here."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from typing import Any

AddArgs = Callable[[argparse.ArgumentParser], None]
Command = Callable[[Any], int]

#: name -> (adds the sub-command's arguments, runs it on the parsed arguments)
COMMANDS: dict[str, tuple[AddArgs, Command]] = {}


def register(name: str, add_args: AddArgs) -> Callable[[Command], Command]:
    """Decorator: ``@register("grid", add_grid_args)`` above the command function."""

    def deco(fn: Command) -> Command:
        if name in COMMANDS:
            raise RuntimeError(f"sub-command {name!r} registered twice")
        COMMANDS[name] = (add_args, fn)
        return fn

    return deco

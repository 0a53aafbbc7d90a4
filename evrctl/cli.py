"""The ``evrctl`` command line.

Subcommands live next to the behaviour they run: each entry of :data:`SUBCOMMANDS`
names a module that provides ``add_cli_arguments(parser)`` and ``run_cli(args) -> int``.

Examples
--------
>>> parser = build_parser()
>>> parser.prog
'evrctl'
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

__all__ = ["SUBCOMMANDS", "build_parser", "main"]

#: ``(name, module, one-line help)`` of every subcommand.
SUBCOMMANDS: list[tuple[str, str, str]] = []
SUBCOMMANDS.append(("jump", "evrctl.tasks.jump",
                    "Jump a gap of unknown width (MuJoCo jumper)"))
SUBCOMMANDS.append(("touch", "evrctl.tasks.touch",
                    "touch a target: measure it and the body in embodied units"))
SUBCOMMANDS.append(("clear", "evrctl.tasks.clear",
                    "measure an opening, decide whether the body fits, pass or stop"))
SUBCOMMANDS.append(("identify", "evrctl.identify_cli",
                    "fit a recorded log (t, phi, u): embodied estimates with 1-sigma"))
SUBCOMMANDS.append(("sweep", "evrctl.sweep",
                    "run a parameter grid of a task on processes or a Dask cluster"))


def build_parser() -> argparse.ArgumentParser:
    """Build the argument parser with every registered subcommand."""
    parser = argparse.ArgumentParser(
        prog="evrctl",
        description=(
            "Embodied Visuomotor Representation: uncalibrated robots that measure distance, "
            "size, actuator dynamics and gravity in units of their own actions."
        ),
    )
    from evrctl import __version__

    parser.add_argument("--version", action="version", version=f"evrctl {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, module_name, help_text in SUBCOMMANDS:
        module = importlib.import_module(module_name)
        sp = sub.add_parser(name, help=help_text, description=module.__doc__ and
                            module.__doc__.strip().splitlines()[0])
        module.add_cli_arguments(sp)
        sp.set_defaults(_run=module.run_cli)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the process exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    run = getattr(args, "_run", None)
    if run is None:
        parser.print_help()
        return 0
    code: int = run(args)
    return code


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

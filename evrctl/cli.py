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
from collections.abc import Collection, Sequence

__all__ = ["SUBCOMMANDS", "build_parser", "main"]

#: ``(name, module, one-line help)`` of every subcommand.
SUBCOMMANDS: list[tuple[str, str, str]] = [
    ("jump", "evrctl.tasks.jump", "jump a gap of unknown width (the MuJoCo jumper)"),
    ("touch", "evrctl.tasks.touch", "touch a target: measure it and the body in embodied units"),
    ("clear", "evrctl.tasks.clear",
     "measure an opening, decide whether the body fits, pass or stop"),
    ("identify", "evrctl.identify_cli",
     "fit a recorded log (t, phi, u): embodied estimates with 1-sigma"),
    ("sweep", "evrctl.sweep", "run a parameter grid of a task on processes or a Dask cluster"),
]


def build_parser(commands: Collection[str] | None = None) -> argparse.ArgumentParser:
    """Build the argument parser.

    Parameters
    ----------
    commands : collection of str, optional
        Subcommands whose modules are imported and whose full options are built; the
        others are listed (name and one-line help) without importing their modules.
        Default: all of them. :func:`main` passes only the command being run, so that
        ``evrctl jump`` does not pay for importing the other behaviours.

    Examples
    --------
    >>> build_parser(commands=("jump",)).parse_args(["jump", "--seed", "3"]).seed
    3
    """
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
        if commands is not None and name not in commands:
            sub.add_parser(name, help=help_text)  # listed only; never parsed
            continue
        module = importlib.import_module(module_name)
        sp = sub.add_parser(name, help=help_text, description=module.__doc__ and
                            module.__doc__.strip().splitlines()[0])
        module.add_cli_arguments(sp)
        sp.set_defaults(_run=module.run_cli)
    return parser


def _command_name(argv: Sequence[str]) -> str | None:
    """The subcommand of ``argv`` (the first token that is not an option), if any."""
    names = {name for name, _, _ in SUBCOMMANDS}
    for token in argv:
        if not token.startswith("-"):
            return token if token in names else None
    return None


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the process exit code."""
    args_list = list(sys.argv[1:] if argv is None else argv)
    name = _command_name(args_list)
    parser = build_parser(commands=None if name is None else (name,))
    args = parser.parse_args(args_list)
    run = getattr(args, "_run", None)
    if run is None:
        parser.print_help()
        return 0
    code: int = run(args)
    return code


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

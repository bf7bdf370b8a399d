"""The ``insgps`` command line.

Each subcommand is a module of this package defining ``NAME``, ``HELP``, ``add_arguments(parser)``
and ``run(args) -> int`` (exit status), and optionally ``NODES`` (the parameter nodes it reads, for
``--set``). Modules are discovered, so adding a subcommand is adding a file. Heavy imports happen
inside ``run`` to keep ``insgps --help`` fast.

The rules every command follows (``--version``, ``-v`` anywhere, ``--set NODE.KEY=VALUE``, exit
status 0/1/2/130, one-line errors instead of tracebacks, Ctrl-C, atomic outputs, argument types
with allowed ranges, ``--start``/``--end``) are in :mod:`insgps_ros.cli._helpers`; :func:`main`
applies them to every subcommand.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import pkgutil
import re
import sys
from types import ModuleType

from insgps_ros.cli import _helpers

_NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
# a value that starts with '-' but is a number or a comma-separated list of numbers
_NEGATIVE_VALUE = re.compile(rf"^-(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?(?:,{_NUMBER})*$")


def join_negative_values(argv: list[str]) -> list[str]:
    """``--opt -1.5,-2,3`` -> ``--opt=-1.5,-2,3``.

    argparse reads a token that starts with '-' and is not a plain negative number as an option, so
    ECEF coordinate lists such as ``--master-position -1640159.96,-3667731.32,4938383.89`` would be
    refused. Joining them into the ``=`` form, which argparse always accepts, fixes that for every
    subcommand without touching argparse internals.
    """
    out: list[str] = []
    for token in argv:
        if (out and out[-1].startswith("--") and "=" not in out[-1] and _NEGATIVE_VALUE.match(token)):
            out[-1] = f"{out[-1]}={token}"
        else:
            out.append(token)
    return out


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("insgps_ros")
    except PackageNotFoundError:
        return "unknown (not installed)"


class _VersionAction(argparse.Action):
    """``--version``, looking the version up only when asked (importlib.metadata costs ~80 ms of
    every command's start-up otherwise); prints like argparse's own version action."""

    def __init__(self, option_strings: list[str], dest: str = argparse.SUPPRESS,
                 default: str = argparse.SUPPRESS,
                 help: str = "show program's version number and exit") -> None:
        super().__init__(option_strings=option_strings, dest=dest, default=default, nargs=0, help=help)

    def __call__(self, parser: argparse.ArgumentParser, namespace: argparse.Namespace,
                 values: object, option_string: str | None = None) -> None:
        sys.stdout.write(f"insgps {_version()}\n")
        parser.exit()


def build_parser() -> tuple[argparse.ArgumentParser, dict[str, ModuleType]]:
    parser = argparse.ArgumentParser(prog="insgps", description="Low-cost INS/GPS navigation (ROS 2 Jazzy)")
    parser.add_argument("--version", action=_VersionAction)
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("-v", "--verbose", action="store_true", default=argparse.SUPPRESS,
                        help="debug logging")
    common.add_argument("--set", action="append", type=_helpers.parse_set, metavar="NODE.KEY=VALUE",
                        default=[], help="override one parameter of the command's parameter files "
                        "(repeatable), e.g. --set mechanization.lowpass_cutoff_hz=20")
    sub = parser.add_subparsers(dest="command", required=True)
    modules: dict[str, ModuleType] = {}
    for info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
        if info.name.startswith("_"):
            continue
        module = importlib.import_module(f"{__name__}.{info.name}")
        name = module.NAME
        sub_parser = sub.add_parser(name, help=module.HELP, description=module.HELP, parents=[common])
        module.add_arguments(sub_parser)
        modules[name] = module
    return parser, modules


def _named_command(argv: list[str]) -> str:
    """The subcommand's name as typed (the first word that is not an option), for messages given
    before the parser has read the line."""
    return next((f"insgps {a}" for a in argv if not a.startswith("-")), "insgps")


def main(argv: list[str] | None = None) -> int:
    """Parse, run the subcommand under the shared rules (see :mod:`insgps_ros.cli._helpers`)."""
    words = sys.argv[1:] if argv is None else argv
    try:
        return _main(words)
    except KeyboardInterrupt:
        # Ctrl-C while the modules are still importing (seconds on a loaded machine): no command
        # has written anything yet
        print(f"{_named_command(words)}: interrupted (no output written)", file=sys.stderr)
        return _helpers.EXIT_INTERRUPTED


def _main(words: list[str]) -> int:
    from insgps_ros.io.errors import DataError
    from insgps_ros.nav.errors import NavError
    from insgps_ros.params.spec import ConfigError

    parser, modules = build_parser()
    args = parser.parse_args(join_negative_values(words))
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.INFO,
                        format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    module = modules[args.command]
    prog = f"insgps {args.command}"
    try:
        _helpers.check_sets(args, tuple(getattr(module, "NODES", ())))
        return int(module.run(args))
    except KeyboardInterrupt:
        print(f"{prog}: interrupted (no output written)", file=sys.stderr)
        return _helpers.EXIT_INTERRUPTED
    except _helpers.UsageError as err:
        print(f"{prog}: {err}", file=sys.stderr)
        return _helpers.EXIT_USAGE
    except ConfigError as err:
        print(f"{prog}: {err}", file=sys.stderr)
        return _helpers.EXIT_USAGE
    except (DataError, NavError) as err:
        print(f"{prog}: {err}", file=sys.stderr)
        return _helpers.EXIT_FAILED
    except BrokenPipeError:                 # e.g. piped into head: not an error of the command
        return _helpers.EXIT_FAILED


if __name__ == "__main__":
    sys.exit(main())

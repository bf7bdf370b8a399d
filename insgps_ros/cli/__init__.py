"""The ``insgps`` command line.

Each subcommand is a module of this package defining ``NAME``, ``HELP``, ``add_arguments(parser)``
and ``run(args) -> int`` (exit status). Modules are discovered, so adding a subcommand is adding a
file. Heavy imports happen inside ``run`` to keep ``insgps --help`` fast.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import pkgutil
import re
import sys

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


def build_parser() -> tuple[argparse.ArgumentParser, dict[str, object]]:
    parser = argparse.ArgumentParser(prog="insgps", description="Low-cost INS/GPS navigation (ROS 2 Jazzy)")
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    sub = parser.add_subparsers(dest="command", required=True)
    modules: dict[str, object] = {}
    for info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
        if info.name.startswith("_"):
            continue
        module = importlib.import_module(f"{__name__}.{info.name}")
        name = module.NAME
        sub_parser = sub.add_parser(name, help=module.HELP, description=module.HELP)
        module.add_arguments(sub_parser)
        modules[name] = module
    return parser, modules


def main(argv: list[str] | None = None) -> int:
    parser, modules = build_parser()
    args = parser.parse_args(join_negative_values(sys.argv[1:] if argv is None else argv))
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.INFO,
                        format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    module = modules[args.command]
    return int(module.run(args))  # type: ignore[attr-defined]


if __name__ == "__main__":
    sys.exit(main())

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
import sys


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
    # argparse reads "-1640159.96,..." as an option; "--opt=-1.0" and "--opt -1.0,..." both work
    # because values that look like negative numbers are accepted by the option parser below.
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.INFO,
                        format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    module = modules[args.command]
    return int(module.run(args))  # type: ignore[attr-defined]


if __name__ == "__main__":
    sys.exit(main())

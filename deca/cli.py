"""`deca SUBCOMMAND ...`: every module deca/cmd_NAME.py is one subcommand.

Each command module defines HELP (one line), add_arguments(parser) and run(args) -> int.
User errors (bad task file, refused table, bad option) are DecaError: printed on one line,
exit status 2, never a traceback.
"""
from __future__ import annotations

import argparse
import importlib
import json
import pkgutil
import sys

import deca
from compiler import __version__
from compiler.engine import Interrupted
from compiler.errors import DecaError


def _commands():
    """Command modules by name; one that fails to import is reported, not fatal to the rest."""
    names = sorted(m.name[4:] for m in pkgutil.iter_modules(deca.__path__)
                   if m.name.startswith("cmd_"))
    out = {}
    for name in names:
        try:
            out[name] = importlib.import_module(f"deca.cmd_{name}")
        except ImportError as exc:
            out[name] = _Broken(name, exc)
    return out


class _Broken:
    """Stands in for a command module that cannot be imported (e.g. a missing extra)."""

    def __init__(self, name, exc):
        self.HELP = f"(unavailable: {exc})"
        self._msg = f"this command cannot run: {exc}"

    def add_arguments(self, p):
        p.add_argument("rest", nargs="*")

    def run(self, args):
        raise DecaError(self._msg)


def build_parser():
    parser = argparse.ArgumentParser(
        prog="deca", description="Discrete-event control of robotic assembly: compile task "
        "files into velocity tables, run and compare insertions in simulation.")
    parser.add_argument("--version", action="version", version=f"deca {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, module in _commands().items():
        p = sub.add_parser(name, help=module.HELP, description=module.HELP)
        module.add_arguments(p)
        p.set_defaults(_run=module.run)
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "_run", None):
        parser.print_help()
        return 2
    try:
        return int(args._run(args) or 0)
    except DecaError as exc:
        print(f"deca {args.command}: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except BrokenPipeError:  # e.g. `deca inspect ... | head`
        sys.stderr.close()
        return 0
    except Interrupted as exc:       # work kept in a journal (compiler/engine.py)
        print(f"deca {args.command}: interrupted: {exc}", file=sys.stderr)
        return 130
    except KeyboardInterrupt:
        print(f"deca {args.command}: interrupted", file=sys.stderr)
        return 130


def emit_json(obj) -> None:
    """Print a report as JSON (the stable shapes are documented in docs/json.md)."""
    json.dump(obj, sys.stdout, indent=2, sort_keys=False)
    sys.stdout.write("\n")

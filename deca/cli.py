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
import re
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


# What the words in the commands' output mean; shown at the end of `deca CMD --help`
# (docs/glossary.md says the same at more length).
TERMS = """\
contact states: a state is the set of contact pairs that touch, written {a-10, 2-e}
  (pairs in the task's place order; null is no contact). A pair is a workpiece vertex and
  a fixture edge (a-10: vertex a on edge 10) or a fixture vertex and a workpiece edge (2-e)."""

TABLE_TERMS = """\
velocity tables: one per (contact state, planned transition), a command at every node of
  a grid over the task's compile region.
  feasible  a direction exists that enables the planned transition and disables every
            other one (margin t > 0): the paper's eq. (20)-(21);
  relaxed   no such direction; the fewest disabling rows were given up (recoverable ones
            first), and the command is the max-min of the rest;
  dropped   the transitions given up at a relaxed node: they may fire, the contingency
            policy then recovers from where they lead.
dead ends: contact states from which no sequence of transitions reaches the goal."""

RUN_TERMS = """\
exit status: 0 the insertion succeeded, 1 it failed (the outcome says why), 2 bad input.
outcomes: success | damage (contact force above the task's damage limit) |
  left_workspace | dead_end (a state the goal cannot be reached from; controllers on the
  net only) | jam | timeout.
events (how often the controller met each case; runtime/executor.py):
  seat           the goal's contacts are made but the part is not yet at the goal pose:
                 move straight into the goal pose's tolerance box
  goal           the goal's contacts at the goal pose: stop
  regain_move    contact lost (unplanned) for longer than 2 mm of travel (above 100 mm/s:
                 a lost pair 1 mm apart): a guarded move back onto the last contact
                 state's pairs, at the approach-speed cap
  in_progress    a state between the source and target of the multi-pair event being
                 commanded (one end of an edge landed flush first): its command goes on
  subset_state   a state outside the policy that contains a policy state (an extra wall
                 contact): that state's command is used
  unknown_state  any other state outside the policy: back off, then hold still
  no_command     no feasible table node near q: back off
  nearest_node   q in a cell that cannot be interpolated (a relaxed or infeasible corner,
                 or the optimal direction jumps): the nearest feasible node's command
  outside_grid   q outside the table's grid: its edge value, clamped
  slowed         the command was capped below the commanded speed: a contact is near and
                 closing (the approach-speed cap)
  lost_contact   no contact after one was made: the command of the state the plan is in
  localise_*     the calibration estimate (docs/uncertainty.md): _update a contact's
                 equation taken, _search an expected contact not yet met moved the
                 estimate, _slid_off a contact lost at a surface's end, _reject a reading
                 that contradicts the estimate (a misreading), _inflate rejections in a row
                 widened it
  approach, spiral, insert, exhausted   the spiral peer's phases (runtime/spiral.py)
unwanted transitions: state changes the controller did not ask for; recoveries: those
  after which a planned change followed."""

EPILOGS = {"run": RUN_TERMS + "\n" + TERMS,
           "compare": ("success below 90 %: the first tested speed whose success rate is "
                       "below 90 %.\n" + RUN_TERMS.split("\n", 1)[1] + "\n" + TERMS)}


class _Parser(argparse.ArgumentParser):
    """argparse, except that an option value may start with '-' and a digit (--q -2,-6,30,
    --offset -1,0): no deca option is spelled like a negative number."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = re.compile(r"^-\.?\d")


def build_parser():
    parser = _Parser(
        prog="deca", description="Discrete-event control of robotic assembly: compile task "
        "files into velocity tables, run and compare insertions in simulation.",
        epilog="Start with docs/walkthrough.md (write a task, inspect, compile, run, "
        "compare). `deca COMMAND --help` explains each command's options and output.")
    parser.add_argument("--version", action="version", version=f"deca {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name, module in _commands().items():
        epilog = getattr(module, "EPILOG", None) or EPILOGS.get(name)
        p = sub.add_parser(name, help=module.HELP, description=module.HELP, epilog=epilog,
                           formatter_class=argparse.RawDescriptionHelpFormatter)
        module.add_arguments(p)
        p.set_defaults(_run=module.run)
    return parser


def load_task_file(path):
    """compiler.task.load.load_task, but a table file given as a task is said to be one."""
    from compiler.task.load import load_task
    try:
        with open(path, "rb") as fh:
            head = fh.read(1024)
    except OSError:
        head = b""
    if b"\x89HDF\r\n\x1a\n" in head or str(path).endswith((".h5", ".hdf5")):
        raise DecaError(f"{path} is a deca table file (written by deca compile), not a task "
                        f"file: deca run, deca compare and deca inspect take table files; "
                        f"give this command a task file (tasks/*.yaml)")
    return load_task(path)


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

"""Subcommands of the ``flightctl`` CLI (one module per group) and what they share.

``COMMANDS`` lists every subcommand with the module that builds it and its one-line help. The
top-level parser is built from this table alone; a command's own arguments are added (its
module imported) only when that command runs or its ``--help`` is asked for, so that
``flightctl --help`` and one-line answers to bad input do not wait for CasADi, SciPy or
matplotlib. Each module has ``build(name, parser)`` that fills in the parser of command
``name`` (description, arguments, ``handler``).
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
from pathlib import Path

from flightctl.io import (
    check_folder,
    check_output_folder,
    check_unlocked,
    is_empty_folder,
    json_text,
    read_record,
    write_atomic,
)
from flightctl.validation import show

__all__ = [
    "COMMANDS",
    "COMMAND_EXITS",
    "EXIT_CODES",
    "EXIT_DIVERGED",
    "EXIT_FAILED",
    "EXIT_OK",
    "EXIT_USAGE",
    "IMPORT_FLAG",
    "WITHOUT_IMPORT",
    "Terminated",
    "UsageError",
    "build_command",
    "check_out_file",
    "check_out_folder",
    "emit_json",
    "flag_error",
    "import_modules",
    "imports_in",
    "interrupt_for",
    "load_spec_arg",
    "on_signal",
    "parse_options",
    "positive_int",
    "print_example",
    "reset_signals",
    "same_option",
    "seed_int",
    "short",
    "stop_requested",
    "stopped",
    "write_atomic",
]


class UsageError(Exception):
    """Bad input at the CLI: reported in one line with exit code 2."""


class Terminated(KeyboardInterrupt):
    """SIGTERM or SIGHUP, raised in the main thread (``flightctl.cli``) so that cleanup runs
    as for Ctrl-C (a handler that catches ``KeyboardInterrupt`` sees it too)."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum


_RECEIVED: list[int] = []
"""the stop signals received during the current command (``on_signal``)"""


def on_signal(signum, frame) -> None:
    """Signal handler of the CLI for SIGINT, SIGTERM and SIGHUP: note the signal, raise
    ``KeyboardInterrupt`` (SIGINT) or ``Terminated`` so that ``finally`` blocks run."""
    _RECEIVED.append(signum)
    raise KeyboardInterrupt() if signum == signal.SIGINT else Terminated(signum)


def stop_requested() -> bool:
    """A stop signal arrived during this command."""
    return bool(_RECEIVED)


def reset_signals() -> None:
    _RECEIVED.clear()


def interrupt_for(exc: BaseException) -> int | None:
    """The signal number when ``exc`` is how a stop signal surfaced, else None.

    That is ``exc`` itself (``KeyboardInterrupt``, ``Terminated``), or any exception raised
    after a stop signal arrived: an exception raised by a signal handler while a C extension
    (CasADi's SWIG wrappers, pyarrow) runs Python code comes back wrapped or replaced, as
    ``SystemError: ... returned a result with an exception set`` or a ``TypeError``.
    """
    if isinstance(exc, Terminated):
        return exc.signum
    if isinstance(exc, KeyboardInterrupt):
        return _RECEIVED[0] if _RECEIVED else signal.SIGINT
    return _RECEIVED[0] if _RECEIVED else None


COMMANDS: dict[str, tuple[str, str]] = {
    "reproduce": ("control", "the paper's Sec. V: Figs. 3 and 4, Table 1, report"),
    "simulate": ("control", "fly a scenario with one controller"),
    "controllers": ("control", "list the registered controllers, their gains and options"),
    "check-assumptions": ("assumptions", "Lemma 1 and Assumptions 5-7 of Lee & Kim (2001)"),
    "trim": ("plant", "steady-flight trim (level, climb, turn, pull-up)"),
    "derivative": ("plant", "state derivative at a given state and input"),
    "linearize": ("plant", "A, B, C, D about a trim"),
    "campaign": ("campaign", "Monte Carlo robustness campaigns (example, check, run, summarize)"),
    "tune": ("tune", "tune a controller's gains by exact gradients over sampled modeling errors"),
    "scenarios": ("scenarios", "list the shipped scenario library"),
    "turbulence": ("environment", "one draw of MIL-F-8785C Dryden turbulence, as CSV"),
    "league": ("league", "the controller league: controllers x scenarios x flight conditions"),
    "falsify": ("falsify", "search a box of initial states for a violation (AeroBench's GCAS)"),
    "checkcase": (
        "checkcase",
        "fly one of NASA's F-16 check cases and compare it with NASA's runs",
    ),
    "envs": ("envs", "the reinforcement-learning environments and the controllers' returns"),
}
"""command -> (module of ``flightctl.commands`` that builds it, one-line help)"""


EXIT_OK = 0
EXIT_FAILED = 1
EXIT_USAGE = 2
EXIT_DIVERGED = 3

EXIT_CODES: dict[str, str] = {
    "0": "done",
    "1": "the computation or the machine failed (a trim that does not converge, a damaged "
    "result file, a full disk, a lost cluster): one line on stderr",
    "2": "bad input (an argument, a file, a spec, or a run too large for the memory): one "
    "line on stderr naming what is wrong; nothing is flown or written",
    "3": "the flight diverged or became non-finite: a result, written in full (in JSON the "
    "non-finite numbers are null, listed in non_finite, and reason says when and why)",
    "128+N": "stopped by signal N (130 Ctrl-C, 143 SIGTERM, 129 SIGHUP); any lock released, "
    "finished chunks kept",
}
"""the exit codes of every command (the CLI reference's table, generated from this)"""

COMMAND_EXITS: dict[str, dict[str, str]] = {
    "reproduce": {"0": "it ran (a claim that does not hold is a finding in report.md)"},
    "simulate": {
        "0": "the flight completed",
        "3": "the flight diverged (the summary says when and why; the files are written)",
    },
    "controllers": {"0": "listed"},
    "check-assumptions": {"0": "the checks were evaluated (a failed assumption is a finding)"},
    "trim": {"0": "converged", "1": "the trim does not converge"},
    "derivative": {"0": "evaluated"},
    "linearize": {"0": "linearised", "1": "the trim does not converge"},
    "campaign example": {"0": "printed"},
    "campaign check": {"0": "the spec is valid and fits in memory"},
    "campaign run": {"0": "finished (diverged runs are results, counted in the summary)"},
    "campaign summarize": {"0": "verified and rebuilt", "1": "a damaged or missing file"},
    "tune": {"0": "tuned and validated"},
    "scenarios": {"0": "listed"},
    "league": {"0": "finished (failed cells are results, listed in league.md)"},
    "league example": {"0": "printed"},
    "checkcase": {
        "0": "every compared channel within tolerance against every reference (or nothing "
        "compared: no --reference)",
        "1": "a channel out of tolerance (deviations.md and checkcase.json say which, when)",
        "3": "the flight diverged (the files are written)",
    },
    "envs": {"0": "listed, and the controllers' returns flown"},
}
"""command -> what its exit codes mean where that is more than ``EXIT_CODES`` says: every
command can exit 1 (a failure), 2 (bad input) and 128+N (a signal); only those listed with 3
exit 3 (``flightctl.commands`` modules add their own row)"""  # fmt: skip


IMPORT_FLAG = "--import"
"""the flag that names a module or script of the user's (its controllers registered on import)"""

WITHOUT_IMPORT = frozenset(
    {
        "reproduce",
        "check-assumptions",
        "trim",
        "derivative",
        "linearize",
        "scenarios",
        "campaign example",
        "league example",
    }
)
"""commands that fly no controller of the user's (every other command, and every command added
later, takes ``--import``)"""


def build_command(name: str, parser) -> None:
    """Fill in ``parser`` for command ``name`` (imports the command's module), and give it
    (and each of its subcommands) ``--import`` unless ``WITHOUT_IMPORT`` lists it."""
    module = __import__(f"flightctl.commands.{COMMANDS[name][0]}", fromlist=["build"])
    module.build(name, parser)
    _add_import_flag(parser, name)


def _add_import_flag(parser, name: str) -> None:
    subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    for action in subs:
        for sub, p in action.choices.items():
            _add_import_flag(p, f"{name} {sub}")
    if subs or name in WITHOUT_IMPORT:
        return
    parser.add_argument(
        IMPORT_FLAG,
        action="append",
        default=[],
        dest="imports",
        metavar="MODULE",
        help="import MODULE first (repeatable): a module name (searched in the current folder "
        "first, as python -m does) or the path of a .py file; the controllers it registers "
        "can then be named, and they fly on Dask workers too",
    )


def imports_in(argv) -> list[str]:
    """The values of ``--import`` in ``argv`` (``--import M`` or ``--import=M``; up to
    ``--``), found before the parser is built: the controllers they register are choices."""
    out = []
    tokens = iter(argv)
    for token in tokens:
        if token == "--":
            break
        if token == IMPORT_FLAG:
            value = next(tokens, None)
            if value is None or value.startswith("-"):
                raise UsageError(f"{IMPORT_FLAG} needs a module name or the path of a .py file")
            out.append(value)
        elif token.startswith(IMPORT_FLAG + "="):
            out.append(token.partition("=")[2])
    return out


def import_modules(modules) -> None:
    """Import each of ``modules`` (``flightctl.plugins.import_user_module``); one-line
    ``UsageError`` for a module that is missing or fails to import."""
    from flightctl.plugins import import_user_module

    for text in modules:
        try:
            import_user_module(text, IMPORT_FLAG)
        except ValueError as exc:
            raise UsageError(str(exc)) from None


def emit_json(obj) -> None:
    """Write ``obj`` as JSON on stdout: the whole document or nothing (it is serialised
    before the first byte is written), a non-finite number as ``null`` (``json_safe``)."""
    sys.stdout.write(json_text(obj))


def positive_int(text: str) -> int:
    """argparse type of a count flag: a whole number >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return value


def seed_int(text: str) -> int:
    """argparse type of a seed flag: a whole number in 0 .. 2**64 - 1 (NumPy's seed range)."""
    try:
        seed = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a whole number; got {text!r}") from None
    if not 0 <= seed < 2**64:
        raise argparse.ArgumentTypeError(f"must be in 0 .. 2**64 - 1; got {seed}")
    return seed


def flag_error(exc, flags: dict) -> Exception:
    """``exc`` under the flag's name when its field is one of ``flags`` (field -> flag)."""
    field = getattr(exc, "field", None)
    return UsageError(str(exc.renamed(flags[field]))) if field in flags else exc


def print_example(text: str, name: str, as_json: bool) -> int:
    """An example spec on stdout: its TOML, or with ``--json`` the text and its parsed form."""
    from flightctl.io import parse_toml

    if as_json:
        emit_json({"text": text, "spec": parse_toml(text, name)})
    else:
        sys.stdout.write(text)
    return 0


def load_spec_arg(path, what: str, load, example: str, flags: dict, adjust=None):
    """The spec of the ``path`` argument (``what`` names it in errors) read by ``load``, then
    ``adjust``-ed (a flag's override, checked like its TOML key); one-line errors."""
    from flightctl.validation import ParameterError

    if not str(path).endswith(".toml"):
        raise UsageError(f"{what} {path!r} must be a .toml file (see '{example}')")
    spec = load(path)
    try:
        return spec if adjust is None else adjust(spec)
    except ParameterError as exc:
        raise flag_error(exc, flags) from None


def short(text, limit: int = 60) -> str:
    """``text`` (an argument the user typed) cut to ``limit`` characters for a message."""
    text = str(text)
    return text if len(text) <= limit else f"{text[: limit - 3]}..."


def parse_options(items, controller: str, known) -> dict:
    """``--option NAME=VALUE`` items (repeatable) as {name: text}; a malformed item, an unknown
    name or one name given twice with different values is a one-line ``UsageError``."""
    options: dict = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or not name:
            raise UsageError(f"--option {show(item)}: write NAME=VALUE, e.g. --option hidden=20")
        if name not in known:
            raise UsageError(
                f"--option {short(name)}: controller {controller} has no such option "
                f"(its options: {', '.join(known) or 'none'})"
            )
        if name in options and not same_option(controller, name, options[name], value):
            raise UsageError(
                f"--option {name}={short(options[name])} and --option {name}={short(value)} "
                "disagree: give the option once"
            )
        options[name] = value
    return options


def same_option(controller: str, name: str, a, b) -> bool:
    """``a`` and ``b`` (a flag's value, an ``--option`` text) mean the same option value."""
    from flightctl.control.registry import parse_option

    try:
        return parse_option(controller, name, a) == parse_option(controller, name, b)
    except ValueError:
        return False  # one of them is not even valid: not the same


def stopped(signum: int, command: str, out, resume: str) -> int:
    """Report a run stopped by ``signum`` (its finished chunks are kept) and how to continue
    (``resume``: the command line); the exit code 128 + signum."""
    how = "interrupted" if signum == signal.SIGINT else f"stopped by {signal.Signals(signum).name}"
    print(
        f"flightctl {command}: {how}; finished chunks are saved in {out}; continue with: {resume}",
        file=sys.stderr,
    )
    return 128 + signum


def _is_cwd(path: Path) -> bool:
    try:
        return path.resolve() == Path.cwd().resolve()
    except OSError:
        return False


def check_out_folder(
    out,
    flag: str = "--out",
    command: str | None = None,
    replace: bool = False,
) -> Path | None:
    """The output folder of ``flag``, checked before any work (``None`` stays ``None``).

    Refused with a one-line ``UsageError``: an empty string; the current folder (``.``) unless
    it is empty; a file; a place where no folder can be made (``/proc/x``, a read-only file
    system: probed by making it and removing it again); with ``command``, a folder that
    ``command`` may not write (``flightctl.io.check_folder``: another command's results, files
    no run recorded, a damaged manifest, or, unless ``replace``, a finished run of ``command``;
    a folder another process is writing, named as that: ``flightctl.io.check_unlocked``). The
    command checks again under the folder's lock (``flightctl.io.OutputFolder``).
    """
    if out is None:
        return None
    text = str(out)
    if not text.strip():
        raise UsageError(f"{flag} must name a folder; got an empty string")
    path = Path(text)
    busy = path.is_dir() and not is_empty_folder(path)
    if busy and _is_cwd(path):
        raise UsageError(
            f"{flag} {text} is the current folder, which is not empty: name a new folder"
        )
    if command is not None:
        try:  # a folder another process is writing: named as that (FolderBusy)
            check_unlocked(path, lambda: check_folder(path, command, replace))
        except ValueError as exc:
            raise UsageError(f"{flag} {exc}") from None
    try:
        check_output_folder(path)
    except ValueError as exc:
        raise UsageError(f"{flag} {exc}") from None
    return path


def check_out_file(out, flag: str = "--out", command: str | None = None) -> Path | None:
    """The output file of ``flag``, checked before any work: not empty, not a folder, in a
    folder that can be made and written (probed; nothing is left behind); with ``command``,
    not in a folder that holds another command's results (or a damaged manifest)."""
    if out is None:
        return None
    text = str(out)
    if not text.strip():
        raise UsageError(f"{flag} must name a file; got an empty string")
    path = Path(text)
    if path.is_dir():
        raise UsageError(f"{flag} {text} is a folder; name a file in it")
    if path.exists() and not os.access(path, os.W_OK):
        raise UsageError(f"{flag} {text}: the file cannot be overwritten (permission denied)")
    if command is not None:
        try:
            rec = read_record(path.parent)
        except ValueError as exc:
            raise UsageError(f"{flag} {text}: {exc}") from None
        if rec is not None and rec.command != command:
            raise UsageError(f"{flag} {text}: {path.parent} holds {rec.describe()}")
    try:
        check_output_folder(path.parent if str(path.parent) else Path("."))
    except ValueError as exc:
        raise UsageError(f"{flag} {text}: {exc}") from None
    return path

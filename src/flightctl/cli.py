"""The ``flightctl`` command line: thin argument parsing around the library.

Each subcommand is built by a module of ``flightctl.commands`` (the table
``flightctl.commands.COMMANDS``); only the command that runs is built, so start-up imports what
that command needs and nothing else. A subcommand's handler returns the exit code. Bad input
raises ``UsageError`` (or ``ValueError`` from the library's validation) and is reported as one
line on stderr with exit code 2, never a traceback; a failure of the computation or the machine
is one line with exit code 1. Warnings raised on the way (NumPy's RuntimeWarnings, ...) are
shown after a command that succeeds and dropped before a one-line error. Ctrl-C, SIGTERM and
SIGHUP end a command alike: ``finally`` blocks run (an output folder's lock is released), one
line, exit code 128 + the signal number (``flightctl.commands.on_signal``).
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
import warnings

from flightctl.commands import (
    COMMANDS,
    EXIT_FAILED,
    EXIT_USAGE,
    UsageError,
    build_command,
    import_modules,
    imports_in,
    interrupt_for,
    on_signal,
    reset_signals,
)

DESCRIPTION = (
    "Nonlinear and adaptive flight control of the F-16: the backstepping and neural-network "
    "adaptive controllers of T. Lee and Y. Kim (J. Guidance, Control, and Dynamics 24(4), "
    "2001) flying a six-degree-of-freedom F-16, the paper's Sec. V reproduced by one "
    "command, and Monte Carlo robustness campaigns."
)
EPILOG = (
    "Run 'flightctl COMMAND --help' for the options of a command. Every command takes --json "
    "for machine-readable output. Exit codes: 0 done, 1 the computation or the machine failed, "
    "2 bad input (one line on stderr; nothing is written), 3 the flight diverged (simulate, "
    "checkcase: a result, written in full), 128+N stopped by signal N."
)


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # argparse's own errors: one line, exit 2
        if message.startswith("argument --controller: invalid choice"):
            message += "; a controller of your own: --import MODULE (or a plugin package)"
        self.exit(2, f"{self.prog}: error: {_fit(message)}\n")


def _command_in(argv: list[str]) -> str | None:
    """The subcommand named in ``argv`` (the first word that is not an option), if any."""
    for token in argv:
        if token in ("-h", "--help", "--version"):
            return None
        if not token.startswith("-"):
            return token if token in COMMANDS else None
    return None


def build_parser(commands=None) -> argparse.ArgumentParser:
    """The parser of ``flightctl``, with the arguments of ``commands`` (names of
    ``COMMANDS``; None: every command) filled in; the others only listed."""
    from flightctl import __version__

    parser = _Parser(prog="flightctl", description=DESCRIPTION, epilog=EPILOG)
    parser.add_argument(
        "--version",
        action="version",
        version=f"flightctl {__version__}",
        help="print the version and exit",
    )
    sub = parser.add_subparsers(
        dest="command", required=True, parser_class=_Parser, metavar="COMMAND", title="commands"
    )
    wanted = set(COMMANDS) if commands is None else set(commands)
    for name, (_, help_text) in COMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        if name in wanted:
            build_command(name, p)
    return parser


def _install_signal_handlers() -> dict:
    if threading.current_thread() is not threading.main_thread():
        return {}
    previous = {}
    for name in ("SIGINT", "SIGTERM", "SIGHUP"):
        sig = getattr(signal, name, None)
        if sig is not None:
            previous[sig] = signal.signal(sig, on_signal)
    return previous


def _shown(c: str) -> str:
    """A character of a message as printed: itself, or its Python escape when it is not
    printable (the line breaks ``str.splitlines`` takes, and every other control character, an
    ESC of a terminal sequence among them: a file's content cannot break or drive the line)."""
    return c if c.isprintable() else repr(c)[1:-1]


MAX_MESSAGE_CHARS = 1000
"""longest error line [characters]: a message that echoes a huge input (a 100,000-character
name) keeps its start (what is wrong) and its end (how to fix it)"""


def _one_line(exc: BaseException) -> str:
    """The message of ``exc`` on one line (a newline or another control character from a
    file's content is escaped: ``_shown``), cut in the middle to ``MAX_MESSAGE_CHARS``."""
    if isinstance(exc, OSError) and exc.strerror and exc.errno is not None:
        # "[Errno 28] No space left on device: 'x'" -> "x: No space left on device"
        where = [str(f) for f in (exc.filename, exc.filename2) if f is not None]
        text = f"{' -> '.join(where)}: {exc.strerror}" if where else exc.strerror
    else:
        text = str(exc)
    return _fit(text)


def _fit(text: str) -> str:
    """``text`` on one line of at most about ``MAX_MESSAGE_CHARS`` characters."""
    text = text.replace("\r\n", "\n")
    text = "".join(map(_shown, text))
    if len(text) > MAX_MESSAGE_CHARS:
        head, tail = MAX_MESSAGE_CHARS * 2 // 3, MAX_MESSAGE_CHARS // 4
        cut = len(text) - head - tail
        text = f"{text[:head]} [... {cut} characters cut ...] {text[-tail:]}"
    return text


def _replay(caught) -> None:
    """Show the warnings recorded during a command that succeeded, through the usual filters."""
    for w in caught:
        warnings.warn_explicit(w.message, w.category, w.filename, w.lineno, source=w.source)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    command = _command_in(argv)
    with warnings.catch_warnings(record=True) as early:  # a plugin ignored, ...: as below
        warnings.simplefilter("default")
        if command is not None:
            # Before the parser: the controllers a module registers are choices of its flags.
            try:
                import_modules(imports_in(argv))
            except BaseException as exc:
                return _failure(command, exc)
        parser = build_parser(() if command is None else (command,))
        args = parser.parse_args(argv)
    reset_signals()
    previous = _install_signal_handlers()
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("default")
            code = int(args.handler(args) or 0)
        _replay(early + caught)
        return code
    except BaseException as exc:
        return _failure(args.command, exc)
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _failure(command: str, exc: BaseException) -> int:
    """The exit code of a command that raised ``exc``, after its one line on stderr."""
    signum = interrupt_for(exc)
    if signum is not None:
        if signum == signal.SIGINT:
            print(f"flightctl {command}: interrupted", file=sys.stderr)
        else:
            name = signal.Signals(signum).name
            print(f"flightctl {command}: stopped by {name}", file=sys.stderr)
        return 128 + signum
    if isinstance(exc, (UsageError, ValueError)):
        print(f"flightctl {command}: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_USAGE
    if isinstance(exc, BrokenPipeError):
        # The reader went away (e.g. "| head"): not an error of ours; silence the flush at exit.
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    if isinstance(exc, (RuntimeError, OSError)):
        # A computation or the machine failed (not the user's input): one line, exit 1.
        print(f"flightctl {command}: failed: {_one_line(exc)}", file=sys.stderr)
        return EXIT_FAILED
    raise exc


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

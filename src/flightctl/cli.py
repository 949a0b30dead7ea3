"""The ``flightctl`` command line: thin argument parsing around the library.

Each group of subcommands lives in ``flightctl.commands.<group>`` and registers itself with
``register(subparsers)``; a subcommand's handler returns the exit code. Bad input raises
``UsageError`` (or ``ValueError`` from the library's validation) and is reported as one line on
stderr with exit code 2, never a traceback.
"""

from __future__ import annotations

import argparse
import sys

from flightctl.commands import GROUPS, UsageError


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # argparse's own errors: one line, exit 2
        self.exit(2, f"flightctl: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="flightctl", description=__doc__.splitlines()[0])
    from flightctl import __version__

    parser.add_argument("--version", action="version", version=f"flightctl {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for register in GROUPS():
        register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.handler(args) or 0)
    except (UsageError, ValueError) as exc:
        print(f"flightctl {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:
        # The reader went away (e.g. "| head"): not an error of ours; silence the flush at exit.
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except (RuntimeError, OSError) as exc:
        # A computation or the machine failed (not the user's input): one line, exit 1.
        print(f"flightctl {args.command}: failed: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"flightctl {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

"""The ``modcal`` command line: the only place that parses argv, prints and chooses exit codes.

Exit codes: 0 success, 1 a bad input or impossible request (one line on stderr), 2 a usage error
(argparse), 3 an internal error (a bug: run again with --verbose for the traceback), 141
(128 + SIGPIPE) quietly when the reader of stdout went away (``| head``; files are written before
printing). Only the grammar is imported up front; each command's module when it runs."""

from __future__ import annotations

import contextlib
import importlib
import logging
import os
import signal
import sys
import traceback

from ..exceptions import ModcalError
from .parser import build_parser


class _Stderr(logging.Handler):
    """The package's log records as ``modcal: warning: ...`` lines on the stderr of the moment."""

    def emit(self, record: logging.LogRecord) -> None:
        print(f"modcal: {record.levelname.lower()}: {record.getMessage()}", file=sys.stderr)


def _configure_logging(verbose: bool) -> None:
    """Warnings (with --verbose also progress) of the package's loggers on stderr, one line each."""
    package = logging.getLogger("modcal_pin")
    package.handlers = [h for h in package.handlers if not isinstance(h, _Stderr)] + [_Stderr()]
    package.setLevel(logging.INFO if verbose else logging.WARNING)
    package.propagate = False


def _later(module: str, name: str):
    """A command of a ``cli`` module, imported when it runs: numpy, Pinocchio and meshcat are
    loaded only once the command line is parsed (``--help`` and usage errors stay fast)."""

    def run(args) -> int:
        return getattr(importlib.import_module(f"{__package__}.{module}"), name)(args)

    return run


COMMANDS = {
    "aim2urdf": _later("kits", "run_aim2urdf"),
    "simulate": _later("commands", "run_simulate"),
    "calibrate": _later("calibrate", "run_calibrate"),
    "cross-validate": _later("cross_validate", "run_cross_validate"),
    "evaluate": _later("commands", "run_evaluate"),
    "view": _later("commands", "run_view"),
    "demo": _later("commands", "run_demo_command"),
    "frames": _later("frames", "run_frames"),
    "select-poses": _later("contact_planning", "run_select_poses"),
    "score-poses": _later("contact_planning", "run_score_poses"),
    "report": _later("report", "run_report"),
    "export": _later("ros", "run_export"),
    "calibrate-kit": _later("kits", "run_calibrate_kit"),
    "simulate-kit": _later("kits", "run_simulate_kit"),
}


def _stdout_closed() -> int:
    """stdout's reader went away: stdout onto /dev/null (so the last flush cannot fail);
    128 + SIGPIPE."""
    with contextlib.suppress(
        OSError, ValueError
    ):  # no file descriptor (captured): nothing to redirect
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    return 128 + signal.SIGPIPE


def main(argv: list[str] | None = None) -> int:
    """``modcal ARGV``: run one command; the exit code (module docstring)."""
    parser = build_parser()
    tokens = list(sys.argv[1:] if argv is None else argv)
    xacro_args: list[str] = []
    if any(":=" in token for token in tokens):  # xacro's name:=value arguments, anywhere
        from .inputs import split_xacro_arguments

        tokens, xacro_args = split_xacro_arguments(tokens)
    try:
        args = parser.parse_args(tokens)
    except SystemExit as done:  # --help (0) or a usage error (2), already printed by argparse
        return int(done.code or 0)
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING,
        format="%(levelname)s %(name)s: %(message)s",
    )
    _configure_logging(args.verbose)
    try:
        from .inputs import check_flags
        from .wording import in_flags

        args.xacro_args = xacro_args
        check_flags(args)
        code = COMMANDS[args.command](args)
        sys.stdout.flush()  # a closed pipe shows here, inside the handlers, not at the exit
        return code
    except ModcalError as err:
        if args.verbose:
            traceback.print_exc()
        print(f"modcal: error: {in_flags(str(err))}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("modcal: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the reader of stdout closed it (| head): stop quietly
        return _stdout_closed()
    except Exception as err:  # a bug, not bad input
        if args.verbose:
            traceback.print_exc()
        print(
            f"modcal: internal error: {type(err).__name__}: {err} (run with --verbose for the "
            "traceback)",
            file=sys.stderr,
        )
        return 3

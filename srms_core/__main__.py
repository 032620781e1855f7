"""Command line: ``python -m srms_core SUBCOMMAND ...`` (also the ``srms`` script).

Subcommands print text, or with ``--json`` the documented JSON (msg_docs/json.md).
Bad input exits with code 2 and one line naming the parameter; so does any other
failure (no traceback on any path). ``--output -`` writes the output file to stdout
(the usual printout then goes to stderr). A closed reader (``srms ... | head``) ends
the program quietly with status 141, as for other tools. Ctrl-C (SIGINT) and SIGTERM end
every command with one line and status 130 (``simulate --output`` first writes the series
so far, marked partial). ``sweep`` exits with 3 when some rows failed (:data:`srms_core.api.sweep.EXIT_BAD_ROWS`).
"""
from __future__ import annotations

import json
import logging
import os
import signal
import sys
import threading

from numpy.linalg import LinAlgError

from . import api, exact
from .cli.commands import arm_from_args  # noqa: F401  (the CLI's ArmModel, as before)
from .cli.commands import check_written_paths
from .cli.parser import build_parser
from .model.arm import load_params


def _empty_option(args) -> str | None:
    """Name of the first option given as an empty (or blank) string, e.g. ``--joints ''``."""
    for name, value in vars(args).items():
        values = value if isinstance(value, list) else [value]
        if any(isinstance(v, str) and not v.strip() for v in values):
            return "--" + name.replace("_", "-")
    return None


def _one_line(text: str, limit: int = 400) -> str:
    text = " ".join(str(text).split())
    return text if len(text) <= limit else text[:limit] + "..."


def _blame(args, error) -> str:
    """The parameters outside the certified domain (srms_core.exact.certify.blame) for a
    numerical failure whose message does not name them already, e.g. a LinAlgError of the
    reduced model; '' when all are inside or the parameters cannot be read."""
    if "certified domain" in str(error) or not hasattr(args, "params"):
        return ""
    try:
        return exact.certify.blame(load_params(args.params))
    except Exception:  # noqa: BLE001 -- only a hint; the error itself is reported
        return ""


#: Exit status of an interrupted command (128 + SIGINT), also for SIGTERM
EXIT_INTERRUPTED = 130


#: Code that calls Python back from C through ctypes, where an exception is printed and
#: dropped ("Exception ignored on calling ctypes callback function"): numba's compiler
_SWALLOWING = ("llvmlite",)
_RETRY_S = 0.05


def _interrupt(signum, frame):
    """SIGINT, SIGTERM: KeyboardInterrupt (one line, status 130, partial output kept).
    Inside numba's compiler, which would swallow it, it is raised again 50 ms later
    (SIGALRM), until it lands in ordinary code."""
    if signum == signal.SIGALRM:
        signum = _PENDING.pop() if _PENDING else None
        if signum is None:
            return
    f = frame
    while f is not None:
        if any(s in f.f_code.co_filename for s in _SWALLOWING):
            _PENDING[:] = [signum]
            signal.setitimer(signal.ITIMER_REAL, _RETRY_S)
            return
        f = f.f_back
    raise KeyboardInterrupt("terminated (SIGTERM)") if signum == signal.SIGTERM else KeyboardInterrupt()


_PENDING: list = []


class _InfoLines(logging.Handler):
    """The core's INFO messages (e.g. parameters under /** that no srms node declares,
    :mod:`srms_core.model.parameter_files`) as ``srms CMD: info: ...`` lines on stderr."""

    def __init__(self, command: str):
        super().__init__(logging.INFO)
        self.command = command

    def emit(self, record):
        print(f"srms {self.command}: info: {_one_line(record.getMessage())}", file=sys.stderr)


def _reader_gone() -> int:
    """stdout's reader went away (``srms ... | head``): stop quietly, as a filter does."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())  # nothing left to flush at exit
    return 141  # 128 + SIGPIPE, what a shell shows for other tools


def main(argv=None) -> int:
    """Run the CLI; every error is one line on stderr and exit code 2 (no traceback)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    where = f"srms {args.command}: error:"
    empty = _empty_option(args)
    if empty:
        print(f"{where} {empty}: empty value", file=sys.stderr)
        return 2
    main_thread = threading.current_thread() is threading.main_thread()
    signals = (signal.SIGINT, signal.SIGTERM, signal.SIGALRM)
    previous = {s: signal.signal(s, _interrupt) for s in signals} if main_thread else {}
    info = _InfoLines(args.command)
    logger = logging.getLogger("srms_core")
    logger.addHandler(info)
    old_level = logger.level
    logger.setLevel(logging.INFO)
    try:
        return _run(args, where)
    except KeyboardInterrupt as e:  # also SIGTERM (_interrupt); the command's own note, if any
        note = _one_line(e) if e.args else ""  # _terminate's, or the command's (what it kept)
        start = "\n" if sys.stderr.isatty() else ""  # after a progress bar
        print(f"{start}srms {args.command}: interrupted{'; ' + note if note else ''}", file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        logger.removeHandler(info)
        logger.setLevel(old_level)
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _run(args, where: str) -> int:
    try:
        check_written_paths(args)  # before the work: a FIFO would block at the end, a folder fail there
        out = args.func(args)
        if isinstance(out, dict):
            text = json.dumps(api.json_safe(out), indent=1)  # json_safe: no NaN/Infinity tokens
        else:
            text = out
    except BrokenPipeError:  # before OSError: the reader of stdout went away (srms ... | head)
        return _reader_gone()
    except (RuntimeError, ArithmeticError, MemoryError, RecursionError, LinAlgError) as e:
        # numerical failures (srms_core.exact.certify.NumericalError names the parameters to blame;
        # before ValueError: LinAlgError is one)
        print(f"{where} {_one_line(e) or type(e).__name__}{_blame(args, e)}", file=sys.stderr)
        return 2
    except ValueError as e:
        print(f"{where} {_one_line(e)}", file=sys.stderr)
        return 2
    except OSError as e:  # e.g. an --output folder that cannot be written
        print(f"{where} {_one_line(f'{e.filename or e}: {e.strerror or type(e).__name__}')}", file=sys.stderr)
        return 2
    except Exception as e:  # noqa: BLE001 -- a bug must still end in one line, not a traceback
        print(f"{where} internal error ({type(e).__name__}: {_one_line(e, 200)})", file=sys.stderr)
        return 2
    if out is not None:  # None: the command wrote its own output (sweep rows, --output -, on stdout)
        stream = sys.stderr if getattr(args, "output", None) == "-" else sys.stdout
        try:
            print(text, file=stream, flush=True)
        except BrokenPipeError:
            return _reader_gone()
    return getattr(args, "exit_status", 0)  # sweep: EXIT_BAD_ROWS when rows failed


if __name__ == "__main__":
    sys.exit(main())

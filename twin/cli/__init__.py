"""The `twin` command line.

Each sub-command lives in its own module of this package with `add_parser(subparsers)` and
`run(args) -> int`. Errors the tool raises on purpose become one line on stderr and their exit
code; `--debug` (before or after the sub-command) shows the traceback instead.

Exit codes shared by every command: 0 done; 1 done, but the result says something is wrong (a
point nobody sees, a pose the robot cannot reach); 2 bad input; INTERNAL_ERROR (3) a bug in the
tool or a plugin, so that scripts never take a crash for a finished run; 130 interrupted; 141
standard output closed by the reader (as the shell reports SIGPIPE).

Warnings (numpy's and trimesh's RuntimeWarnings on absurd numbers) are held back while a command
runs: a refused input gets its one line only; otherwise they are shown when it ends.
"""

from __future__ import annotations

import _thread
import argparse
import contextvars
import gc
import importlib
import os
import signal
import sys
import threading
import warnings
from collections.abc import Sequence

from ..errors import InputError, TwinError
from ..parallel import one_blas_thread
from .output import Output, json_stdout

INTERNAL_ERROR = 3
BROKEN_PIPE = 141
COMMANDS = ("plan", "parts", "plugins", "place", "matrix", "demo", "export", "plot_sampling",
            "simulate")


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line and exit 2, as for every bad input
        self.exit(2, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The command line's parser: every sub-command's, or only `command`'s (a module of
    COMMANDS), when the command line names it."""
    parser = _Parser(prog="twin", description="Plan, verify and program robotic line-laser scans.")
    parser.add_argument("--debug", action="store_true", help="show tracebacks of errors")
    parser.add_argument("--version", action="version", version=f"%(prog)s {version()}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for name in COMMANDS if command is None else (command,):
        importlib.import_module(f"{__name__}.{name}").add_parser(sub)
    for command in sub.choices.values():
        # SUPPRESS: absent after the sub-command, it leaves the value given before it.
        command.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                             help="show tracebacks of errors")
    return parser


def version() -> str:
    """The installed package's version (its metadata: what pip and `twin --version` report)."""
    from importlib.metadata import PackageNotFoundError
    from importlib.metadata import version as installed

    try:
        return installed("scan-path-twin")
    except PackageNotFoundError:  # run from a source tree that was never installed
        return "unknown (not installed)"


def named_command(argv: Sequence[str]) -> str | None:
    """The COMMANDS module the command line names (its first word after the options of `twin`
    itself), None where it names none: then every sub-command's parser is built, for the help
    or the error that lists them."""
    words = [w for w in argv if w != "--debug"]
    # Only a command's own spelling: 'plot_sampling' is no command, and its error lists them all.
    module = (words[0].replace("-", "_") if words and not words[0].startswith("-")
              and "_" not in words[0] else None)
    return module if module in COMMANDS else None


def main(argv: Sequence[str] | None = None) -> int:
    one_blas_thread()
    argv = sys.argv[1:] if argv is None else list(argv)
    # Only the named command's module is imported (each imports its own options' modules).
    args = build_parser(named_command(argv)).parse_args(argv)
    try:
        with warnings.catch_warnings(record=True) as held:
            code = _run(args)
    except BaseException:  # re-raised for --debug: every warning comes with the traceback
        _show(held)
        raise
    if code != InputError.exit_code or args.debug:
        _show(held)
    return code


# The collector's first threshold in a `twin` process: Python's 700 allocations collect the
# young objects of the imports (tens of thousands of modules' functions and classes) hundreds
# of times; at 5000 the default plan's `twin simulate` spends 0.07-0.08 CPU-s collecting
# instead of 0.13-0.14 (3 paired runs), peak memory alike.
GC_THRESHOLD = 5000


def console() -> None:
    """The `twin` program (its console script, `python -m twin`): `main`, then exit.

    The objects still alive are frozen out of the garbage collector first, so the interpreter's
    way out does not collect a heap it is about to hand back whole (measured on the default
    plan's `twin simulate`: 0.15-0.18 of ~4.3 CPU-seconds, 0.02-0.04 frozen). Exit handlers run
    as ever; only in-process callers of `main` (tests, scripts) keep their collector untouched.
    """
    gc.set_threshold(GC_THRESHOLD, *gc.get_threshold()[1:])
    code = main()
    gc.freeze()
    sys.exit(code)


def _show(held: list[warnings.WarningMessage]) -> None:
    for w in held:
        warnings.showwarning(w.message, w.category, w.filename, w.lineno)


class _CtrlC:
    """Within the block, Ctrl-C raises KeyboardInterrupt as Python's own handler does, and again
    every RETRY_S until the command has stopped: a library that catches BaseException (trimesh's
    optional imports do, while it loads) swallowed it, and the command went on to exit 0.

    A repeat is held back while a KeyboardInterrupt is being handled (cleanup in an except
    block); a forked child behaves as with Python's handler. Only the main thread can install
    it; elsewhere the block changes nothing.
    """

    RETRY_S = 0.2

    def __init__(self) -> None:
        self.pressed = threading.Event()
        self._done = threading.Event()
        self._pid = os.getpid()
        self._previous = None
        self._repeater: threading.Thread | None = None

    def __enter__(self) -> _CtrlC:
        if threading.current_thread() is threading.main_thread():
            self._previous = signal.signal(signal.SIGINT, self._handler)
        return self

    def __exit__(self, *exc: object) -> None:
        self._done.set()
        # The repeater may have sent one more interrupt as it saw _done: it must reach this
        # handler (which now ignores it), not the one restored below, which would raise it
        # anywhere later (seen in logging's shutdown under load).
        if self._repeater is not None:
            self._repeater.join()
        if self._previous is not None:
            signal.signal(signal.SIGINT, self._previous)

    def _handler(self, signum: int, frame: object) -> None:
        if os.getpid() == self._pid:
            if self._done.is_set() or isinstance(sys.exc_info()[1], KeyboardInterrupt):
                return
            if not self.pressed.is_set():
                self.pressed.set()
                self._repeater = threading.Thread(target=self._repeat, daemon=True)
                self._repeater.start()
        raise KeyboardInterrupt

    def _repeat(self) -> None:
        while not self._done.wait(self.RETRY_S):
            _thread.interrupt_main(signal.SIGINT)

    def stopped(self) -> None:
        """The interrupt has reached the command's end: no more repeats."""
        self._done.set()


def _run(args: argparse.Namespace) -> int:
    with _CtrlC() as ctrl_c:
        return _run_stopping(args, ctrl_c)


def _run_stopping(args: argparse.Namespace, ctrl_c: _CtrlC) -> int:
    try:
        # In a context of its own: what the command sets there (limits, worker counts) ends
        # with it, as in a process of its own.
        args.output = Output.of(args)
        with json_stdout(args.output):
            code = int(contextvars.copy_context().run(args.run, args) or 0)
        if ctrl_c.pressed.is_set():  # swallowed on the way: the command still stops here
            raise KeyboardInterrupt
        sys.stdout.flush()  # a closed pipe surfaces here, not in the interpreter's exit
        return code
    except TwinError as exc:
        if args.debug:
            raise
        print(f"twin {args.command}: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        ctrl_c.stopped()
        print(f"twin {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # The reader of our stdout left (`twin plan ... | head`): files are written already;
        # point stdout at nothing so that the interpreter's final flush does not fail again.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return BROKEN_PIPE
    except Exception as exc:  # a bug, not the input: still one line; --debug shows it
        if args.debug:
            raise
        print(f"twin {args.command}: internal error: {type(exc).__name__}: {exc} "
              "(run with --debug for the traceback)", file=sys.stderr)
        return INTERNAL_ERROR


if __name__ == "__main__":
    console()

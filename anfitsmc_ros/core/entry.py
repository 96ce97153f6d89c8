# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""The one way a command line of the package ends: an exit code and, on failure, one line.

Every ``main()`` is wrapped by :func:`command`; which error gives which code: docs/CORE.md,
section 9.
"""
from __future__ import annotations

import atexit
import errno
import functools
import gc
import sys
from typing import Callable, TypeVar

#: Exit codes shared by every command line.
EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT, EXIT_INTERRUPTED = 0, 1, 2, 130

#: OSError numbers that mean the run failed, not that the user named a bad path.
_RUN_FAILURES = {errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EIO, errno.ENOMEM, errno.EPIPE,
                 errno.ECONNREFUSED, errno.ECONNRESET, errno.ETIMEDOUT, errno.EHOSTUNREACH,
                 errno.ENETUNREACH, errno.EADDRNOTAVAIL}

Main = TypeVar('Main', bound=Callable[..., int])


def one_line(text: object) -> str:
    """``text`` on one line (newlines and runs of blanks folded): the first line is read."""
    return ' '.join(str(text).split())


def describe_os_error(err: OSError) -> str:
    """``'<reason>: <path>'`` of an OSError, the path quoted; the reason alone if it has none."""
    reason = err.strerror or str(err) or type(err).__name__
    paths = [p for p in (err.filename, getattr(err, 'filename2', None)) if p is not None]
    return reason + ''.join(f': {str(p)!r}' for p in paths)


def exit_code_of(err: BaseException) -> tuple[int, str]:
    """Give the exit code and the one-line message for an expected failure ``err``.

    Raises ``err`` again when it is not one (a bug: it keeps its traceback).
    """
    if isinstance(err, KeyboardInterrupt):
        return EXIT_INTERRUPTED, 'interrupted'
    if isinstance(err, MemoryError):
        return EXIT_FAILED, f'out of memory{": " + str(err) if str(err) else ""}'
    if isinstance(err, UnicodeError):
        return EXIT_BAD_INPUT, f'not UTF-8 text ({one_line(err)})'
    if isinstance(err, OSError):
        failed = err.errno in _RUN_FAILURES or isinstance(err, (ConnectionError,
                                                                TimeoutError))
        if err.errno is None and err.filename is None:
            failed = True       # dask, sockets: a service that did not answer
        return (EXIT_FAILED if failed else EXIT_BAD_INPUT), describe_os_error(err)
    if isinstance(err, ValueError):
        return EXIT_BAD_INPUT, one_line(err)
    if isinstance(err, RuntimeError):
        return EXIT_FAILED, one_line(err)
    raise err


_exit_collection_skipped = False


def skip_final_collection() -> None:
    """Have this process skip the interpreter's last cyclic garbage collection at exit.

    The kernels leave numba's and llvmlite's objects by the hundred thousand, and Python's last
    collection walks them all: 1-2 s of each node's stop on a busy 2-core machine, and a flight
    stops its nodes one after the other (docs/NODES.md, `fly`). The collection frees nothing
    the end of the process would not: every file of the package is closed, every bag flushed,
    before ``main()`` returns. ``gc.freeze`` from an exit handler (atexit runs before that
    collection) leaves the objects alive until the process is gone.
    """
    global _exit_collection_skipped
    if not _exit_collection_skipped:
        _exit_collection_skipped = True
        atexit.register(gc.freeze)


def freeze_heap() -> None:
    """Take every object alive now out of the cyclic garbage collector's reach, after a sweep.

    For a process that has loaded its kernels and is about to run a control loop: numba's and
    llvmlite's objects (over 100 000 in a controller) made each full collection walk them all,
    46-99 ms measured, 12-25 control periods at 250 Hz in which nothing answers. Objects made
    afterwards are collected as before; the frozen ones stay until the process ends, which is
    what a node's would do anyway.
    """
    gc.collect()
    gc.freeze()


def run_command(prog: str, body: Callable[[], int | None]) -> int:
    """Run ``body()`` and return its exit code; an expected failure prints one line instead.

    ``SystemExit`` (argparse's usage errors, ``--help``) passes through untouched. The process
    skips its last garbage collection (:func:`skip_final_collection`).
    """
    skip_final_collection()
    try:
        return body() or EXIT_OK
    except (Exception, KeyboardInterrupt) as err:
        code, text = exit_code_of(err)
        try:
            print(f'{prog}: error: {text}', file=sys.stderr, flush=True)
        except OSError:     # stderr itself is gone: the exit code still says it
            pass
        return code


def command(prog: str) -> Callable[[Main], Main]:
    """Decorate a ``main(argv=None) -> int`` so it ends as :func:`run_command` says."""
    def wrap(main: Main) -> Main:
        @functools.wraps(main)
        def wrapped(*args, **kwargs) -> int:
            return run_command(prog, lambda: main(*args, **kwargs))
        return wrapped  # type: ignore[return-value]
    return wrap

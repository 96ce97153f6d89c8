# Copyright 2026 The anfitsmc_ros Authors
# SPDX-License-Identifier: Apache-2.0
"""A node's compiled kernels loaded (or compiled) on a thread of their own.

Loading a law's kernels from the cache takes a second or two, compiling them a minute: a node
that did it in its constructor answered nothing (not even its parameter services) meanwhile.
With :class:`KernelLoad` the node is built and spun at once and holds back only what needs the
kernels (the controller takes no odometry, so commands nothing), saying so until they are in.
"""
from __future__ import annotations

import threading
import time
from typing import Callable, Sequence

from anfitsmc_ros.core.warm import cold_parts, compile_kernels, describe, units


class KernelLoad:
    """Load ``parts`` for ``laws`` (:func:`core.warm.compile_kernels`) on a daemon thread.

    ``log`` takes the compilation's announcement and progress when a part is not in the cache
    (a loaded cache is silent). ``then`` runs on the thread after the load (what the node
    builds from the kernels: numba's first call of a process costs a second of its own);
    ``load`` is the load itself (default compile_kernels).
    """

    def __init__(self, parts: Sequence[str], laws: Sequence[str],
                 log: Callable[[str], None], then: Callable[[], None] | None = None,
                 load: Callable[..., None] | None = None) -> None:
        self.parts, self.laws = tuple(parts), tuple(laws)
        self.what = describe(units(self.parts, self.laws))
        #: Whether the kernels are being compiled (not in the cache) rather than loaded.
        self.compiling = bool(cold_parts(self.parts, self.laws))
        #: What stopped the load, if anything (the node cannot command without its kernels).
        self.error: BaseException | None = None
        self.seconds: float | None = None
        self._done = threading.Event()
        self._load = compile_kernels if load is None else load
        self._then = then
        self._log = log
        self._thread = threading.Thread(target=self._run, name='kernel load', daemon=True)
        self._thread.start()

    def _run(self) -> None:
        start_s = time.monotonic()
        try:
            self._load(self.parts, self._log, laws=self.laws)
            if self._then is not None:
                self._then()
        except BaseException as err:    # reported by the node: it exits, it does not command
            self.error = err
        finally:
            self.seconds = time.monotonic() - start_s
            self._done.set()

    @property
    def done(self) -> bool:
        """Whether the load ended, well or not (:attr:`error`)."""
        return self._done.is_set()

    @property
    def ready(self) -> bool:
        """Whether the kernels are in: the node may run them."""
        return self._done.is_set() and self.error is None

    def wait(self, timeout_s: float | None = None) -> bool:
        """Wait until the load ended (at most ``timeout_s``); return whether the kernels are in."""
        self._done.wait(timeout_s)
        return self.ready

    def state(self) -> str:
        """Say where the load is, for the log and /diagnostics (nothing once it is in)."""
        if self.error is not None:
            return (f'the kernels of {self.what} could not be loaded: '
                    f'{type(self.error).__name__}: {self.error}')
        if self.ready:
            return ''
        return (f'compiling the kernels of {self.what} (once for this version of the core)'
                if self.compiling else f'loading the kernels of {self.what}')

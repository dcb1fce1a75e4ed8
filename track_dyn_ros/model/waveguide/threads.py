"""Thread and BLAS control of the wave solver: frequencies are solved on parallel threads, each
with single-threaded OpenBLAS (the dense eigenproblems are small; OpenBLAS' own threads lose on a
shared machine)."""
from __future__ import annotations

import ctypes
import os
import threading

_OPENBLAS_LOCAL_SETTERS: list | None = None
_OPENBLAS_LOCK = threading.Lock()


def single_thread_blas() -> None:
    """Limit OpenBLAS to one thread *in the calling thread* (thread-pool initializer).

    The dense eigenproblems are small (n <= ~1500); OpenBLAS' own threads gain little on them and
    lose a lot on a shared machine (busy-waiting threads). Parallelism comes from solving
    frequencies concurrently instead. Uses ``openblas_set_num_threads_local`` (OpenBLAS >= 0.3.27)
    of every OpenBLAS loaded in the process; a no-op where that is not available.
    """
    global _OPENBLAS_LOCAL_SETTERS
    with _OPENBLAS_LOCK:
        if _OPENBLAS_LOCAL_SETTERS is None:
            setters = []
            try:
                with open("/proc/self/maps") as fh:
                    paths = sorted({line.split()[-1] for line in fh
                                    if "openblas" in line.lower() and ".so" in line.split()[-1]})
            except OSError:
                paths = []
            for path in paths:
                try:
                    setter = ctypes.CDLL(path).openblas_set_num_threads_local
                except (OSError, AttributeError):
                    continue
                setter.argtypes, setter.restype = [ctypes.c_int], ctypes.c_int
                setters.append(setter)
            _OPENBLAS_LOCAL_SETTERS = setters
    for setter in _OPENBLAS_LOCAL_SETTERS:
        setter(1)


def default_workers() -> int:
    """Threads used over frequencies by default: min(4, number of CPUs)."""
    return max(1, min(4, os.cpu_count() or 1))

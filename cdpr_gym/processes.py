"""What the helper processes (the master loop process, the HIL rig process) share: their niceness, their end, and
exceptions that cross a process boundary."""

from __future__ import annotations

import os
import pickle

from cdpr_gym.errors import DeviceError

__all__ = ["renice", "end_process", "portable_exception", "restore_exception"]


def renice(nice: int) -> int:
    """Add `nice` to this process's niceness (negative: a larger share of the CPU, which needs CAP_SYS_NICE, e.g.
    root); the niceness it has after (unchanged where not permitted)."""
    if nice:
        try:
            os.nice(int(nice))
        except OSError:  # not permitted: keep the normal priority
            pass
    return os.getpriority(os.PRIO_PROCESS, 0)


def end_process(proc, timeout: float = 10.0) -> None:
    """Wait up to `timeout` s for a process to exit, then terminate it, then kill it (5 s each); one never
    started is left alone."""
    if proc.pid is None:
        return
    proc.join(timeout=timeout)
    for stop in (proc.terminate, proc.kill):
        if not proc.is_alive():
            return
        stop()
        proc.join(timeout=5.0)


def portable_exception(exc: BaseException | None, fallback: type[BaseException] = DeviceError):
    """An exception as (class, message, attributes) that pickles (attributes that do not are given as repr; a class
    that does not, as `fallback`)."""
    if exc is None:
        return None
    attrs = {}
    for k, v in vars(exc).items():
        if isinstance(v, BaseException):
            v = portable_exception(v, fallback)
        try:
            pickle.dumps(v)
        except Exception:
            v = repr(v)
        attrs[k] = v
    cls = type(exc)
    try:
        pickle.dumps(cls)
    except Exception:
        cls = fallback
    return cls, str(exc), attrs


def restore_exception(portable, fallback: type[BaseException] = DeviceError) -> BaseException | None:
    """The exception `portable_exception` described (the same class, message and attributes; `fallback` with the
    message where it cannot be rebuilt)."""
    if portable is None:
        return None
    cls, message, attrs = portable
    try:
        exc = cls.__new__(cls)
        BaseException.__init__(exc, message)
        for k, v in attrs.items():
            if isinstance(v, tuple) and len(v) == 3 and isinstance(v[0], type) and issubclass(v[0], BaseException):
                v = restore_exception(v, fallback)
            setattr(exc, k, v)
        return exc
    except Exception:
        return fallback(message)

"""The HIL rig served by a process of its own (`RigProcess`), as real buses and motors share no GIL with the
driver.
"""

from __future__ import annotations

from cdpr_gym.errors import DeviceError
from cdpr_gym.processes import end_process, portable_exception, renice, restore_exception
from cdpr_gym.testbench.rig import hil_rig

__all__ = ["RigProcess"]


class RigProcess:
    """`hil_rig(**rig_kwargs)` served by a process of its own (multiprocessing, forkserver), so the emulated buses
    and the MuJoCo physics share no GIL with the driver and the core loop of the caller, as the real master's
    buses and motors do not. Its attributes and measurement are HilRig's: `ports`, `config`, `geometry`,
    `time_scale`, `sim_time()`, `evaluate(trace)`, `summary()`; `proc` is the process (kill it to pull both
    buses). nice: added to its niceness (negative: the emulated hardware keeps its share of a loaded CPU, as real
    motors have their own processors; needs CAP_SYS_NICE, else ignored). close() stops it."""

    def __init__(self, start_timeout: float = 120.0, nice: int = 0, **rig_kwargs):
        import multiprocessing as mp

        ctx = mp.get_context("forkserver")
        self._conn, child = ctx.Pipe()
        self.proc = ctx.Process(target=_serve_rig, args=(child, rig_kwargs, nice), name="hil-rig", daemon=True)
        self.proc.start()
        child.close()
        try:
            status, value = self._recv(start_timeout)
            if status == "error":
                raise value
        except BaseException:
            self.close()
            raise
        self.ports, self.config, self.geometry, self.time_scale = (
            value["ports"], value["config"], value["geometry"], value["time_scale"])

    def _gone(self) -> DeviceError:
        self.proc.join(timeout=1.0)
        return DeviceError(f"HIL rig process exited (code {self.proc.exitcode}): both emulated buses are gone")

    def _recv(self, timeout: float):
        try:
            if not self._conn.poll(timeout):
                raise DeviceError(f"HIL rig process: no answer within {timeout:.0f} s")
            status, value = self._conn.recv()
        except (EOFError, OSError):  # the process died: its end of the pipe is closed or reset
            raise self._gone() from None
        return status, restore_exception(value) if status == "error" else value

    def _call(self, kind: str, *args, timeout: float = 60.0):
        try:
            self._conn.send((kind, *args))
        except OSError:  # a broken pipe: the process died
            raise self._gone() from None
        status, value = self._recv(timeout)
        if status == "error":
            raise value
        return value

    def sim_time(self) -> float:
        return self._call("sim_time")

    def evaluate(self, trace: dict) -> dict:
        return self._call("evaluate", trace, timeout=300.0)

    def summary(self) -> dict:
        return self._call("summary")

    def close(self) -> None:
        """Stop the buses and end the process."""
        if self.proc.is_alive():
            try:
                self._conn.send(("stop",))
            except (OSError, ValueError):
                pass
        end_process(self.proc)
        self._conn.close()

    def __enter__(self) -> RigProcess:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _serve_rig(conn, rig_kwargs: dict, nice: int = 0) -> None:
    """The rig process: build the rig, answer the measurement calls until stop (or the caller is gone)."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the caller ends the rig
    renice(nice)
    try:
        rig = hil_rig(**rig_kwargs)
    except BaseException as exc:
        conn.send(("error", portable_exception(exc)))
        return
    try:
        conn.send(("ready", {"ports": rig.ports, "config": rig.config, "geometry": rig.geometry,
                             "time_scale": rig.time_scale}))
        calls = {"sim_time": rig.sim_time, "evaluate": rig.evaluate, "summary": rig.summary}
        while True:
            try:
                kind, *args = conn.recv()
            except (EOFError, OSError):
                break
            if kind == "stop":
                break
            try:
                conn.send(("ok", calls[kind](*args)))
            except Exception as exc:
                conn.send(("error", portable_exception(exc)))
    finally:
        rig.close()

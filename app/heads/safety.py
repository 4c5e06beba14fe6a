"""The safety layer between the engine and any head: limits, watchdog, e-stop, faults.

:class:`SafeHead` wraps a :class:`~app.heads.base.Head` and is itself one. The rules, in the
order they are applied to each command:

1. **E-stop latch.** After :meth:`SafeHead.estop` every command is ignored until
   :meth:`SafeHead.release`.
2. **Refusal.** A command of unknown kind or with a NaN/inf value is refused and the head is
   stopped (status says which command).
3. **Fault.** While the driver is faulted, commands are ignored; the head was stopped when
   the fault was detected and the bus thread reconnects with backoff.
4. **Angle.** A position increment that would take an axis past a soft limit is cut to
   the limit. A velocity towards a limit is cut so that the axis, going on at it for one
   watchdog horizon and then braking at ``max_accel``, stops at the limit:
   ``v <= a (sqrt(T^2 + 2 d / a) - T)``, ``d`` the distance left, ``T`` the horizon
   (watchdog period plus the bus thread's poll period plus a margin). Re-checked on every
   ``hold`` too, so that a held velocity slows down as the limit nears; a ``hold`` in
   velocity motion is sent again each time (and, for a driver with ``refresh_s``, by the
   bus thread between frames), since the hardware drivers turn a velocity into a position
   goal a short horizon ahead (see :mod:`app.heads.dynamixel`).
5. **Speed.** ``|v| <= max_speed`` per axis (ballistic moves run at the driver's profile
   speed, ``max_speed`` as well).
6. **Acceleration.** A velocity differs from the last one sent by at most
   ``max_accel * dt``, ``dt`` the time since the last command sent (at most one watchdog
   period). The angle rule wins over this one: braking for a limit is never delayed.
7. **Watchdog.** No fresh command (any kind, ``hold`` included) for ``watchdog_s``: the head
   is stopped and the status says so; the next command re-arms it.

**The engine never waits on the bus.** Every driver call is made by one thread of the
SafeHead, the bus thread: :meth:`~SafeHead.command` and :meth:`~SafeHead.read` hand their
request to it and wait at most ``wait_s`` (5 ms by default, an eighth of a 25 fps frame)
for it to be done, then return whatever the bus does: ``read`` with the last good state, a
``command`` left running or waiting. A newer command supersedes one still waiting (a
``hold`` does not supersede a real command); a command still waiting ``deadline_s`` after
its call is dropped as stale. Requests of an operator (e-stop, release, clear faults,
close) go first and are waited for longer.

Driver exceptions (serial faults, timeouts, garbled/CRC-failed replies, hardware error
flags) never reach the caller: an operation is retried ``retries`` times with exponential
backoff (``backoff_s``, 2x, 4x...; not for non-retryable faults); if it still fails the head
is stopped (best effort), the status turns to ``fault`` with the error, and the bus thread
calls the driver's ``reconnect()`` with backoff until it works (then ``ok``).
On exit (context manager, :func:`atexit`, :meth:`close`) the head is stopped.
"""

from __future__ import annotations

import atexit
import functools
import math
import threading
import time
import weakref
from typing import Any

from tracker.types import HeadCommand, HeadState

from .base import Head, SoftLimits, status_dict
from .bus import BusThread, _describe, _Failed, _Job
from .clamping import max_speed_toward_limit

__all__ = ["SafeHead", "max_speed_toward_limit"]

_KINDS = ("hold", "position", "velocity", "stop")
_COUNTERS = (
    "commands", "sent", "clamped", "refused", "ignored", "superseded", "expired", "retries",
    "faults", "reconnects", "watchdog_stops",
)  # fmt: skip


class SafeHead(BusThread):
    """A head whose commands always respect the soft limits, with watchdog and e-stop.

    Parameters
    ----------
    head : Head
        The driver (or simulator adapter).
    limits : SoftLimits, optional
        Soft limits; the driver's own ``limits`` if omitted.
    watchdog_s : float
        Longest time without a command before the head is stopped.
    retries : int
        Extra attempts of a failed driver operation.
    backoff_s : float
        Wait before the first retry (doubled for each next one).
    reconnect_s : tuple of float
        First and largest wait between two reconnection attempts.
    register_atexit : bool
        Stop the head when the interpreter exits.
    clock : callable
        Time source (s) of the rules (watchdog, acceleration); the waits of the callers
        are always in wall-clock time.
    wait_s : float
        Longest wait of :meth:`command` and :meth:`read` for the bus thread.
    deadline_s : float
        A command the bus thread could not begin within this time of its call is dropped.
    control_wait_s : float
        Longest wait of :meth:`estop`, :meth:`release` and :meth:`close` (an operator's
        request, not the engine's).

    A driver with a ``keepalive_s`` attribute is read by the bus thread whenever nothing was
    exchanged with it for that long (a hardware bus watchdog then trips only when this
    process or the link is gone). A driver with a ``refresh_s`` attribute has its velocity
    sent again by the bus thread whenever none was sent for that long while the engine is
    alive (its position goals lie a horizon ahead shorter than a frame of a slow engine).

    Notes
    -----
    Thread-safe: the callers (engine, capture thread, user interface) only hand requests to
    the bus thread, the only one that calls the driver. :meth:`read` never blocks on a
    faulted head: it returns the last good state.
    """

    def __init__(
        self,
        head: Head,
        limits: SoftLimits | None = None,
        *,
        watchdog_s: float,
        retries: int = 3,
        backoff_s: float = 0.002,
        reconnect_s: tuple[float, float] = (0.05, 1.0),
        register_atexit: bool = True,
        clock: Any = time.monotonic,
        wait_s: float = 0.005,
        deadline_s: float = 0.1,
        control_wait_s: float = 1.0,
    ) -> None:
        if not (math.isfinite(watchdog_s) and watchdog_s > 0.0):
            raise ValueError(f"watchdog_s must be a positive number; got {watchdog_s!r}")
        if retries < 0 or backoff_s < 0.0:
            raise ValueError("retries and backoff_s must be >= 0")
        if not (wait_s >= 0.0 and deadline_s > 0.0 and control_wait_s >= 0.0):
            raise ValueError("wait_s, control_wait_s must be >= 0 and deadline_s > 0")
        self.head = head
        self.limits = limits if limits is not None else head.limits
        self.watchdog_s = float(watchdog_s)
        self.retries = int(retries)
        self.backoff_s = float(backoff_s)
        self.reconnect_s = reconnect_s
        self.wait_s = float(wait_s)
        self.deadline_s = float(deadline_s)
        self.control_wait_s = float(control_wait_s)
        self._clock = clock
        self._poll_s = min(0.01, self.watchdog_s / 5.0)
        self.horizon_s = self.watchdog_s + self._poll_s + 0.01
        self._state = HeadState()
        self._state_t = -math.inf
        self._mode = "stopped"  # "stopped" | "velocity" | "position"
        self._vel = [0.0, 0.0, 0.0]  # last velocity sent
        self._req = [0.0, 0.0, 0.0]  # last velocity asked (a hold goes on towards it)
        self._last_cmd_t = clock()
        self._last_sent_t = -math.inf  # the first command may change velocity by a * watchdog_s
        self._last_io_t = clock()
        keepalive = getattr(head, "keepalive_s", None)
        self.keepalive_s: float | None = float(keepalive) if keepalive else None
        refresh = getattr(head, "refresh_s", None)
        self.refresh_s: float | None = float(refresh) if refresh else None
        self._estop = False
        self._fault: str | None = None
        self._next_reconnect = 0.0
        self._reconnect_wait = reconnect_s[0]
        self._closed = False
        self._stopping = False  # close() asked: no more requests
        self._state_name = "stopped"
        self._message = "not yet commanded"
        self._last_error: str | None = None
        self.last_sent: HeadCommand | None = None
        self.max_wait_s = 0.0  # longest wait of a command() or read() caller so far
        self.counters = dict.fromkeys(_COUNTERS, 0)
        self._start_bus()
        if register_atexit:
            ref = weakref.ref(self)
            self._atexit = lambda: (lambda s: s.close() if s is not None else None)(ref())
            atexit.register(self._atexit)

    # --- context manager --------------------------------------------------------------------
    def __enter__(self) -> SafeHead:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Stop the head, end the bus thread, close the driver. Idempotent."""
        if self._closed or self._stopping:
            return
        job = self._submit_control(self._close_now)
        job.done.wait(max(self.control_wait_s, 2.0))
        self._stopping = self._closed = True
        with self._q:
            self._q.notify_all()
        if threading.current_thread() is not self._thread:
            self._thread.join(timeout=1.0)
        if hasattr(self, "_atexit"):
            atexit.unregister(self._atexit)

    def _close_now(self) -> None:
        try:
            self._call(self.head.stop, retries=1)
        except _Failed:
            pass
        self._closed = True
        self._set("closed", "closed: head stopped")
        close = getattr(self.head, "close", None)
        if close is not None:
            try:
                close()
            except Exception:  # noqa: BLE001 - shutting down; nothing left to protect
                pass

    # --- reading ----------------------------------------------------------------------------
    def read(self) -> HeadState:
        """The head's state now; the last good one if the driver is faulted or the bus does
        not answer within :attr:`wait_s`. Never raises, never waits longer."""
        if self._fault is not None or self._closed or self._stopping:
            return self._state
        with self._q:
            job = self._pending_read
            if job is None:
                job = self._pending_read = _Job(functools.partial(self._fresh_state, 0.0))
                self._q.notify_all()
        self._await(job)
        return self._state

    def _fresh_state(self, max_age: float) -> HeadState:
        if self._clock() - self._state_t > max_age:
            self._state = self._call(self.head.read)
            self._state_t = self._clock()
        return self._state

    # --- commands ---------------------------------------------------------------------------
    def command(self, cmd: HeadCommand) -> None:
        """Apply ``cmd`` after the safety rules (module docstring). Never raises; returns
        within :attr:`wait_s` whatever the bus does (the command then goes out later)."""
        with self._q:
            self.counters["commands"] += 1
            if self._closed or self._stopping or self._estop or self._fault is not None:
                self.counters["ignored"] += 1
                return
            now = self._clock()
            self._last_cmd_t = now  # the engine is alive: feeds the watchdog
            old = self._pending_cmd
            if old is not None and getattr(cmd, "kind", None) == "hold":
                job = old  # the command still waiting goes on; a hold adds nothing to it
            else:
                job = self._pending_cmd = _Job(functools.partial(self._command, cmd, now))
                if old is not None:
                    self.counters["superseded"] += 1
                    old.done.set()
                self._q.notify_all()
        self._await(job)

    def _command(self, cmd: HeadCommand, now: float) -> None:
        """The rules of the module docstring; run by the bus thread."""
        if self._closed or self._estop or self._fault is not None:
            self.counters["ignored"] += 1
            return
        kind = getattr(cmd, "kind", None)
        try:
            values = [float(cmd.tilt), float(cmd.verg_dom), float(cmd.verg_nondom)]
        except (TypeError, ValueError, AttributeError, OverflowError):
            values = [math.nan] * 3
        if kind not in _KINDS or not all(math.isfinite(v) for v in values):
            self.counters["refused"] += 1
            self._last_error = f"refused command {cmd!r}"
            self._halt("stopped", f"refused command (unknown kind or non-finite value): {cmd!r}")
            return
        if kind == "hold":
            if self._mode == "velocity":
                self._resend_velocity(now)
            if self._state_name == "watchdog":
                self._set("stopped", self._message)
            return
        if kind == "stop":
            self._halt("stopped", "stopped by command")
            return
        state = self._fresh_state(0.0)
        angles = (state.tilt, state.verg_dom, state.verg_nondom)
        if kind == "position":
            inc = []
            for lim, x, d in zip(self.limits.axes(), angles, values, strict=True):
                goal = lim.clamp(x + d)
                inc.append(goal - x)
            if inc != values:
                self.counters["clamped"] += 1
            self._send(HeadCommand("position", *inc), now)
            self._mode = "position"
            self._vel = [0.0, 0.0, 0.0]
        else:
            vel = self._limit_velocity(values, state, now, accel=True)
            if vel != values:
                self.counters["clamped"] += 1
            self._send(HeadCommand("velocity", *vel), now)
            self._mode = "velocity"
            self._vel = vel
            self._req = values
        self._set("ok", f"{kind} command")

    def _resend_velocity(self, now: float) -> None:
        """Go on towards the velocity asked, within the rules; the driver's position goal
        moves ahead with it (rule 4)."""
        state = self._fresh_state(min(0.05, self.watchdog_s / 2.0))
        vel = self._limit_velocity(list(self._req), state, now, accel=True)
        self._send(HeadCommand("velocity", *vel), now)
        self._vel = vel

    def _limit_velocity(
        self, values: list[float], state: HeadState, now: float, *, accel: bool
    ) -> list[float]:
        angles = (state.tilt, state.verg_dom, state.verg_nondom)
        measured = (state.tilt_vel, state.verg_dom_vel, state.verg_nondom_vel)
        dt = min(max(now - self._last_sent_t, 0.0), self.watchdog_s)
        out = []
        for i, lim in enumerate(self.limits.axes()):
            v = min(max(values[i], -lim.max_speed), lim.max_speed)
            if accel:
                ref = self._vel[i] if self._mode == "velocity" else measured[i]
                dv = lim.max_accel * dt
                v = min(max(v, ref - dv), ref + dv)
            x = angles[i]
            if v > 0.0:
                v = min(v, max_speed_toward_limit(lim.max - x, lim.max_accel, self.horizon_s))
            elif v < 0.0:
                v = max(v, -max_speed_toward_limit(x - lim.min, lim.max_accel, self.horizon_s))
            out.append(v + 0.0)  # -0.0 -> 0.0
        return out

    def _send(self, cmd: HeadCommand, now: float) -> None:
        self._call(self.head.command, cmd)
        self.counters["sent"] += 1
        self.last_sent = cmd
        self._last_sent_t = now

    def stop(self) -> None:
        """Halt every axis (a command like any other: ignored under e-stop). Never raises."""
        self.command(HeadCommand("stop"))

    def _halt(self, state: str, message: str) -> None:
        """Stop the head now, whatever the mode (bus thread)."""
        self._mode = "stopped"
        self._vel = [0.0, 0.0, 0.0]
        self._set(state, message)
        self._call(self.head.stop)
        self.last_sent = HeadCommand("stop")

    # --- e-stop -----------------------------------------------------------------------------
    def estop(self) -> None:
        """Halt all axes at once and latch: later commands are ignored until :meth:`release`.

        Latched at once; waits at most ``control_wait_s`` for the stop to be on the bus.
        """
        self._estop = True  # before the hand-over: a command waiting for the bus is ignored
        self._set("estop", "emergency stop (latched): release() to command again")
        self._submit_control(self._estop_now).done.wait(self.control_wait_s)

    def _estop_now(self) -> None:
        self._set("estop", "emergency stop (latched): release() to command again")
        try:
            self._mode = "stopped"
            self._vel = [0.0, 0.0, 0.0]
            self._call(self.head.stop)
        except _Failed:
            pass
        if self._fault is None:
            self._set("estop", "emergency stop (latched): release() to command again")

    def release(self) -> None:
        """Unlatch the e-stop; the head stays stopped until the next command."""
        self._submit_control(self._release_now).done.wait(self.control_wait_s)

    def _release_now(self) -> None:
        self._estop = False
        self._last_cmd_t = self._clock()
        if self._fault is None:
            self._set("stopped", "e-stop released")

    @property
    def estopped(self) -> bool:
        return self._estop

    # --- faults -----------------------------------------------------------------------------
    def _enter_fault(self, message: str) -> None:
        first = self._fault is None
        self._fault = message
        self._last_error = message
        self._mode = "stopped"
        self._vel = [0.0, 0.0, 0.0]
        if first:
            self.counters["faults"] += 1
            self._reconnect_wait = self.reconnect_s[0]
            self._next_reconnect = self._clock() + self._reconnect_wait
            try:  # best effort: the link may be gone
                self.head.stop()
            except Exception:  # noqa: BLE001
                pass
        self._set("fault", f"fault, head stopped: {message}")

    def clear_faults(self, timeout: float = 10.0) -> bool:
        """Ask the driver to clear hardware errors (e.g. reboot servos) and reconnect.

        Parameters
        ----------
        timeout : float
            Longest wait for the bus thread (s).

        Returns
        -------
        bool
            True if the head is usable again.
        """
        job = self._submit_control(self._clear_faults_now)
        return bool(job.done.wait(timeout) and job.result)

    def _clear_faults_now(self) -> bool:
        clear = getattr(self.head, "clear_faults", None)
        try:
            if clear is not None:
                clear()
            else:
                self._reconnect_driver()
        except Exception as e:  # noqa: BLE001
            self._enter_fault(_describe(e))
            return False
        self._recovered("hardware errors cleared")
        return True

    def _reconnect_driver(self) -> None:
        rec = getattr(self.head, "reconnect", None)
        if rec is not None:
            rec()
        else:
            self.head.stop()  # no reconnect: a successful stop proves the link is back

    def _recovered(self, how: str) -> None:
        was = self._fault
        self._fault = None
        self._mode = "stopped"
        self._vel = [0.0, 0.0, 0.0]
        self._state_t = -math.inf
        self._last_cmd_t = self._clock()
        if self._estop:
            self._set("estop", f"{how} (after: {was}); e-stop still latched")
        else:
            self._set("stopped", f"{how} (after: {was}); head stopped until commanded")

    def _set(self, state: str, message: str) -> None:
        if self._fault is not None and state != "fault":
            return
        self._state_name = state
        self._message = message

    # --- status -----------------------------------------------------------------------------
    def status(self) -> dict[str, Any]:
        """``ok``, ``state``, ``message``, ``last_error``, per-axis ``axes``, ``counters``,
        ``limits`` (degrees) and the driver's own status under ``driver``. Never raises."""
        try:
            drv = self.head.status()
        except Exception as e:  # noqa: BLE001
            drv = {"error": _describe(e)}
        axes = drv.get("axes") if isinstance(drv, dict) else None
        state = self._state_name
        if self._estop and state != "fault":
            state = "estop"
        return status_dict(
            state,
            self._message,
            last_error=self._last_error,
            axes=axes if isinstance(axes, dict) else None,
            counters=dict(self.counters),
            limits=self.limits.to_dict(),
            watchdog_s=self.watchdog_s,
            driver=drv,
            estop=self._estop,
            mode=self._mode,
            max_wait_ms=round(self.max_wait_s * 1e3, 3),
        )

"""Progress of the long commands on stderr: what runs, the time elapsed and an estimate of what is left.

One display for every long command (``fit``, ``cohort``, ``sensitivity``,
``sweep``, ``lanechange study``, ``demo``):

* on a terminal, one status line rewritten in place (at most ten times a
  second), with lasting lines (a stage finished, a driver failed) printed
  above it;
* when stderr is not a terminal (a log file, a batch job), plain lines: the
  lasting ones, and the status every :data:`PLAIN_INTERVAL` seconds (the
  first after that long, so that a short command stays silent, the last
  when the work ends);
* with ``--quiet``, nothing.

:class:`CountProgress` follows a count of equal steps (records simulated,
model evaluations); the time left is the elapsed time per step times the
steps left.  :class:`FitProgress` follows the stage events of
:func:`identification.fit.runner.fit_cohort`: each driver announces its
stages and their expected costs (``identification.fit.plan``), the display
measures how fast the finished stages went and estimates the rest from the
remaining cost, the drivers running at once, and the fraction of the
current stages done.  Estimates, not promises: the first appears when the
first stage has finished.
"""

from __future__ import annotations

import math
import sys
import threading
import time

__all__ = ["format_duration", "StatusLine", "CountProgress", "FitProgress", "counted_map", "PLAIN_INTERVAL"]

PLAIN_INTERVAL = 30.0
"""float: least time between two status lines when stderr is not a terminal [s]."""
_TTY_INTERVAL = 0.1
_RUNNING_CAP = 0.95  # a running stage is credited at most this fraction of its cost from the clock alone


def format_duration(seconds) -> str:
    """``"42 s"``, ``"3 min 05 s"``, ``"1 h 02 min"`` for a duration [s]."""
    if seconds is None or not math.isfinite(seconds):
        return "?"
    s = max(int(round(seconds)), 0)
    if s < 60:
        return f"{s} s"
    if s < 3600:
        return f"{s // 60} min {s % 60:02d} s"
    return f"{s // 3600} h {s % 3600 // 60:02d} min"


def _is_tty(stream) -> bool:
    isatty = getattr(stream, "isatty", None)
    try:
        return bool(isatty and isatty())
    except ValueError:  # a closed stream
        return False


class StatusLine:
    """A status line on ``stream`` (default stderr) and lasting lines above it.

    Parameters
    ----------
    stream : file, optional
        Where the lines go (default ``sys.stderr``).
    quiet : bool, optional
        Write nothing.
    tty : bool, optional
        Rewrite the status in place (default: when ``stream`` is a terminal);
        False: plain lines.
    interval : float, optional
        Least time between two plain status lines [s].
    clock : callable, optional
        Monotonic clock [s] (tests pass a fake one).
    """

    def __init__(self, stream=None, *, quiet=False, tty=None, interval=PLAIN_INTERVAL, clock=time.monotonic):
        self.stream = sys.stderr if stream is None else stream
        self.quiet = bool(quiet)
        self.tty = _is_tty(self.stream) if tty is None else bool(tty)
        self.interval = float(interval)
        self.clock = clock
        self._width = 0
        self._last = -math.inf if self.tty else clock()
        self._text = ""
        self._plain = None
        self._lock = threading.RLock()

    def _write(self, text):
        try:
            self.stream.write(text)
            self.stream.flush()
        except (OSError, ValueError):  # a closed pipe must not stop the work
            pass

    def _erase(self):
        if self._width:
            self._write("\r" + " " * self._width + "\r")
            self._width = 0

    def status(self, text, *, force=False) -> None:
        """Show ``text`` as the current status.

        On a terminal at most every 0.1 s unless ``force``; in plain lines
        every ``interval`` seconds, and with ``force`` (the end of the work)
        only once a status line has been printed.
        """
        if self.quiet:
            return
        with self._lock:
            now = self.clock()
            self._text = text
            if self.tty:
                if not force and now - self._last < _TTY_INTERVAL:
                    return
                self._last = now
                pad = max(self._width - len(text), 0)
                self._write("\r" + text + " " * pad)
                self._width = len(text)
            elif (now - self._last >= self.interval or (force and self._plain is not None)) and text != self._plain:
                self._last = now
                self._plain = text
                self._write(text + "\n")

    def line(self, text) -> None:
        """Print ``text`` as a lasting line (above the status on a terminal)."""
        if self.quiet:
            return
        with self._lock:
            if self.tty:
                self._erase()
                self._write(text + "\n")
                if self._text:
                    self._write(self._text)
                    self._width = len(self._text)
            else:
                self._write(text + "\n")

    def close(self) -> None:
        """Erase the status line (a terminal); nothing is left half-written."""
        if self.quiet:
            return
        with self._lock:
            if self.tty:
                self._erase()
            self._text = ""


class CountProgress:
    """``progress(step, total, text)``: a count of ``total`` equal steps.

    Shows ``[step/total] text, 12 s elapsed, about 30 s left`` (the time
    left from the mean time per finished step).

    Parameters
    ----------
    stream, quiet, tty, interval, clock
        As :class:`StatusLine`.
    finished : bool, optional
        ``step`` counts the steps finished (True), or names the step that
        starts (False, default: ``step - 1`` are finished).
    """

    def __init__(
        self, stream=None, *, quiet=False, tty=None, interval=PLAIN_INTERVAL, clock=time.monotonic, finished=False
    ):
        self.line = StatusLine(stream, quiet=quiet, tty=tty, interval=interval, clock=clock)
        self.finished = bool(finished)
        self._t0 = None

    def __call__(self, step, total, text="") -> None:
        now = self.line.clock()
        if self._t0 is None:
            self._t0 = now
        elapsed = now - self._t0
        step, total = int(step), int(total)
        done = step if self.finished else max(step - 1, 0)
        left = f", about {format_duration(elapsed / done * (total - done))} left" if done and total > done else ""
        self.line.status(
            f"[{step}/{total}] {text}, {format_duration(elapsed)} elapsed{left}",
            force=step >= total,
        )

    def done(self) -> None:
        """Erase the status line."""
        self.line.close()


def counted_map(map_fn, progress, *, chunk, what=""):
    """A ``map(fn, items)`` that calls ``map_fn`` on chunks of ``chunk`` items and reports each.

    The results are those of ``map_fn(fn, items)``, in order; after each
    chunk, ``progress(n_done, n_total, what)``.
    """
    chunk = max(int(chunk), 1)

    def mapped(fn, items):
        items = list(items)
        out = []
        for i in range(0, len(items), chunk):
            out.extend(map_fn(fn, items[i : i + chunk]))
            progress(len(out), len(items), what)
        return out

    return mapped


class _Driver:
    """What :class:`FitProgress` knows of one driver's fit."""

    def __init__(self, plan):
        self.plan = dict(plan) if plan else {}
        self.done = 0.0
        self.stage = None
        self.part = ""
        self.started = None
        self.fraction = 0.0
        self.finished = False
        self.credited = set()

    @property
    def total(self):
        return float(sum(self.plan.values()))

    def weight(self, stage):
        return float(self.plan.get(stage, 0.0))

    def credit(self, stage):
        """Count ``stage`` as done (once); its weight, 0 if it was counted before."""
        if stage in self.credited:
            return 0.0
        self.credited.add(stage)
        w = self.weight(stage)
        self.done += w
        return w


class FitProgress:
    """The progress events of a fit (``fit_cohort(progress=...)``) as a status line and lasting lines.

    Thread-safe: with a Dask engine the drivers' events arrive on the
    client's thread.

    Parameters
    ----------
    stream, quiet, tty, interval, clock
        As :class:`StatusLine`.
    show_stages : bool, optional
        Print a lasting line for every finished stage (default); False: only
        for finished and failed drivers (the demo).
    indent : str, optional
        Prefix of the lasting lines.
    """

    def __init__(
        self,
        stream=None,
        *,
        quiet=False,
        tty=None,
        interval=PLAIN_INTERVAL,
        clock=time.monotonic,
        show_stages=True,
        indent="",
    ):
        self.out = StatusLine(stream, quiet=quiet, tty=tty, interval=interval, clock=clock)
        self.clock = clock
        self.show_stages = bool(show_stages)
        self.indent = indent
        self._t0 = clock()
        self._drivers = {}
        self._todo = []
        self._resumed = 0
        self._default_plan = None
        self._measured_weight = 0.0
        self._measured_time = 0.0
        self._lock = threading.RLock()

    # -- events -------------------------------------------------------------------
    def __call__(self, ev) -> None:
        with self._lock:
            self._handle(ev)

    def _driver(self, name):
        if name not in self._drivers:
            self._drivers[name] = _Driver(self._default_plan)
            if name not in self._todo:
                self._todo.append(name)
        return self._drivers[name]

    def _close_stage(self, d, now):
        if d.stage is None:
            return
        w = d.credit(d.stage)
        if d.started is not None and w > 0:
            self._measured_weight += w
            self._measured_time += max(now - d.started, 0.0)
        d.stage, d.part, d.started, d.fraction = None, "", None, 0.0

    def _handle(self, ev):
        now = self.clock()
        stage, event, name = ev.get("stage"), ev.get("event"), ev.get("driver") or ""
        if stage == "cohort":
            self._todo = [str(x) for x in ev.get("todo", ())]
            self._resumed = len(ev.get("resumed", ()))
            self._show(force=True)
            return
        if not name:
            return
        d = self._driver(name)
        if d.finished and stage != "driver":
            return  # a late event relayed from a worker
        if stage == "driver":
            if event == "start":
                plan = [(str(s), float(w)) for s, w in ev.get("plan") or ()]
                if plan:
                    d.plan = dict(plan)
                    if self._default_plan is None:
                        self._default_plan = plan
                        for other in self._drivers.values():
                            if not other.plan:
                                other.plan = dict(plan)
            elif event in ("done", "failed"):
                self._close_stage(d, now)
                d.finished = True
                if event == "failed":
                    self.out.line(f"{self.indent}{name}: FAILED: {ev.get('message', '')}")
                else:
                    self.out.line(f"{self.indent}{name}: finished, {format_duration(now - self._t0)} elapsed")
                self._show(force=True)
            return
        if event == "start":
            self._close_stage(d, now)
            d.stage, d.started, d.part, d.fraction = str(stage), now, "", 0.0
            self._show()
        elif event == "progress" and stage == d.stage:
            d.part = str(ev.get("part", ""))
            d.fraction = min(max(float(ev.get("fraction", 0.0)), 0.0), 1.0)
            self._show()
        elif event == "done":
            took = now - d.started if d.started is not None and stage == d.stage else None
            if stage == d.stage:
                self._close_stage(d, now)
            else:  # a stage loaded from its checkpoint: done, not timed
                d.credit(stage)
            if self.show_stages:
                cost = ev.get("fun")
                cost_text = f", cost {float(cost):.6g}" if _is_number(cost) else ""
                took_text = f" in {format_duration(took)}" if took is not None else ""
                self.out.line(f"{self.indent}{name}: {stage} done{took_text}{cost_text}")
            self._show()

    # -- the estimate -------------------------------------------------------------
    def estimate(self):
        """``(fraction done, seconds left or None)`` of the whole fit, from what has been seen."""
        with self._lock:
            now = self.clock()
            rate = self._measured_weight / self._measured_time if self._measured_time > 0 else None
            default_total = float(sum(w for _, w in self._default_plan)) if self._default_plan else 0.0
            total = done = 0.0
            running = 0
            for name in self._todo:
                d = self._drivers.get(name)
                if d is None:
                    total += default_total
                    continue
                t = d.total if d.plan else default_total
                total += t
                if d.finished:  # done or failed: nothing of it is left, whatever it announced
                    done += t
                    continue
                credit = d.done
                if d.stage is not None:
                    running += 1
                    w = d.weight(d.stage)
                    clock_credit = min(rate * (now - d.started), _RUNNING_CAP * w) if rate else 0.0
                    credit += max(d.fraction * w, clock_credit)
                done += min(credit, t) if t else credit
            if total <= 0:
                return 0.0, None
            fraction = min(done / total, 1.0)
            if not rate:
                return fraction, None
            return fraction, max(total - done, 0.0) / (rate * max(running, 1))

    def _show(self, force=False):
        now = self.clock()
        n_total = len(self._todo)
        n_done = sum(1 for n in self._todo if n in self._drivers and self._drivers[n].finished)
        running = [
            f"{n} {d.stage}{' (' + d.part + ')' if d.part else ''}"
            for n, d in self._drivers.items()
            if d.stage is not None and not d.finished
        ]
        fraction, left = self.estimate()
        parts = [
            f"fit {fraction:.0%}: {n_done}/{n_total} drivers done"
            + (f" ({self._resumed} resumed)" if self._resumed else "")
        ]
        if running:
            parts.append(", ".join(running))
        parts.append(f"{format_duration(now - self._t0)} elapsed")
        if n_done < n_total:
            parts.append(f"about {format_duration(left)} left" if left is not None else "estimating time left")
        self.out.status(" | ".join(parts), force=force)

    def close(self) -> None:
        """Erase the status line."""
        self.out.close()


def _is_number(value) -> bool:
    try:
        return math.isfinite(float(value))
    except (TypeError, ValueError):
        return False

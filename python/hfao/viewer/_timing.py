"""A frame's phases timed by the GPU itself, read a few frames late, so that no frame
waits for its own timings: the CUDA phases (heights, lighting) between CUDA events
on the current stream, the OpenGL ones (upload, draw) in timer queries. With numpy
the CUDA phases are the host's own time (they run on it, synchronously). Frames are
timed start to start, so the frame rate is what the pipeline sustains while one
frame's drawing overlaps the next one's lighting."""

from __future__ import annotations

import time
from contextlib import contextmanager

import numpy as np

PHASES = ("heights", "lighting", "upload", "draw", "frame")
CUDA_PHASES = PHASES[:2]
GL_PHASES = PHASES[2:4]
#: Frames in flight before their timings are read (reading sooner would wait).
LAG = 3


class _Slot:
    """One frame in flight: its phase marks and its OpenGL queries (reused)."""

    def __init__(self, ctx):
        self.queries = {name: ctx.query(time=True) for name in GL_PHASES}
        self.marks = []
        self.busy = False


class FrameClock:
    """`start()` each frame, `mark()` at each CUDA phase boundary (three a frame),
    `gl(name)` around the OpenGL phases; `times` holds every finished frame's
    seconds per phase (PHASES). `settle()` waits for the frames in flight."""

    def __init__(self, ctx, xp):
        self.ctx, self.xp = ctx, xp
        self.times = {phase: [] for phase in PHASES}
        self._slots = [_Slot(ctx) for _ in range(LAG + 1)]
        self._next = 0
        self._current = None
        self._started = None  # when the latest frame started (perf_counter)

    def start(self) -> None:
        now = time.perf_counter()
        if self._started is not None:
            self.times["frame"].append(now - self._started)
        self._started = now
        slot = self._slots[self._next]
        if slot.busy:  # LAG frames ago: its work is done by now, or nearly
            self._read(slot)
        slot.busy, slot.marks = True, []
        self._current = slot
        self._next = (self._next + 1) % len(self._slots)

    def mark(self) -> None:
        if self.xp is np:
            self._current.marks.append(time.perf_counter())
        else:
            event = self.xp.cuda.Event()
            event.record()
            self._current.marks.append(event)

    @contextmanager
    def gl(self, name: str):
        with self._current.queries[name]:
            yield

    def settle(self) -> None:
        """Wait for every frame in flight and take its timings; the latest frame's
        start-to-start time is then its start to the end of its drawing."""
        if self._started is None:
            return
        self.ctx.finish()
        if self.xp is not np:
            self.xp.cuda.get_current_stream().synchronize()
        self.times["frame"].append(time.perf_counter() - self._started)
        self._started = None
        for k in range(len(self._slots)):  # oldest first
            slot = self._slots[(self._next + k) % len(self._slots)]
            if slot.busy:
                self._read(slot)

    def _read(self, slot: _Slot) -> None:
        marks = slot.marks
        if self.xp is np:
            spans = [b - a for a, b in zip(marks, marks[1:])]
        else:
            marks[-1].synchronize()
            spans = [self.xp.cuda.get_elapsed_time(a, b) / 1e3 for a, b in zip(marks, marks[1:])]
        for phase, seconds in zip(CUDA_PHASES, spans):
            self.times[phase].append(seconds)
        for name, query in slot.queries.items():
            self.times[name].append(query.elapsed / 1e9)
        slot.busy = False

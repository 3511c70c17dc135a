"""The rules of the ``track`` task, once, for N cars: start draws, progress, checkpoints, the
five reward terms of eq. 2, the stall rule, the episode ends, the state S_t (computed by
:mod:`mjdrive.observation`) and the info keys.

Both envs run this one implementation: the single env (``mjdrive.suite.track.TrackTask``,
behind ``mjdrive.suite.load`` and ``gymnasium.make``) with N = 1, the vector env
(``mjdrive.vector.TrackVectorEnv``) with N cars. Every per-step operation is elementwise over
``(N,)`` arrays, with ``math`` for the transcendental functions
(:func:`mjdrive.elementwise.map_float`), so car i of N gets exactly the numbers of a car
alone; one car (an int ``rows``) runs the same operations on Python scalars. Only the
per-episode start (random draws, checkpoint order) runs car by car; it happens once an
episode. Each car draws from its own ``np.random.RandomState`` (the single env's
``task.random``), in the same order.

The physics is not read here: the callers pass what the rules need (sim time, pose, wall
contact, divergence, rangefinder readings) as ``(N,)`` / ``(N, 8)`` arrays.
"""

from __future__ import annotations

import bisect
import math

import numpy as np

from mjdrive import observation
from mjdrive.car import N_RAYS
from mjdrive.elementwise import any_car as _any
from mjdrive.elementwise import is_one_car as _one
from mjdrive.elementwise import map_float
from mjdrive.elementwise import not_car as _not
from mjdrive.elementwise import where_car as _where
from mjdrive.start_focus import StartFocus, make_start_focus

#: New forward progress (m) that restarts the stall clock.
STALL_DISTANCE = 1.0
#: Backward motion (m of arc length per step) below which r_rev's backward term is not paid.
BACKWARD_TOLERANCE = 0.02
#: The reward terms of eq. 2, in the order they are summed (and the info keys that hold them).
TERMS = ("r_goal", "r_col", "r_cp", "r_rev", "r_time")
#: The info keys (``task.diagnostics`` of the single env), in their order.
DIAGNOSTICS = (
    "arc_length", "start_arc_length", "distance", "progress", "checkpoint",
    "checkpoints_passed", "collision", "stalled", "goal", "diverged", "sim_time", "speed",
    "x", "y", "yaw", *TERMS,
)  # fmt: skip
#: The rows of ``Rules._reported``, by their info key.
_REPORTED = ("arc_length", "start_arc_length", "distance", "progress", "sim_time", "speed")
#: The first rows of ``Rules._f`` (the first six: _REPORTED's), by their attribute name; the
#: reward terms (:data:`TERMS`) follow them, then the two checkpoint lookups (``_next_ahead``,
#: ``_last_ahead``), which only ``_set_next`` writes.
_FLOATS = ("s", "start_s", "max_progress", "progress", "elapsed", "speed", "goal_progress",
           "progress_mark", "last_progress_time", "prev_x", "prev_y", "start_time",
           "prev_time")  # fmt: skip
_N_FLOATS = len(_FLOATS)
#: The rows ``after_step`` stores: the floats and the terms.
_N_STORED = _N_FLOATS + len(TERMS)
#: Cars up to which the scalar ``Track.project`` (plain Python) beats ``project_batch``
#: (numpy); the two are bit-identical, so this changes only the speed.
_SCALAR_PROJECT = 6


class Rules:
    """The episode bookkeeping of N cars of one configured ``TrackTask``, as ``(N,)`` arrays.

    Args:
        task: A configured ``TrackTask`` (it validated the options); its settings (track,
            start protocol, jitter, reward magnitudes, stall, noise, ``d_max``, ``v_max``) are
            read, its episode state (this object, for the single env) is not.
        randoms: One ``np.random.RandomState`` per car (starts, jitter, noise), used in the
            order a single car uses its own.

    The per-step cost is a fixed number of numpy calls whatever N is, so it is kept small:
    the state the diagnostics report lives in one ``(6, N)`` block, and each car's next and
    last checkpoint are kept at hand instead of looked up every step.
    """

    def __init__(self, task, randoms: list[np.random.RandomState]):
        n = self.num_cars = len(randoms)
        self.random = randoms
        self.track = task.track
        self.dynamic_start = task.dynamic_start
        self.continuous = task.continuous
        self.start_period = task.start_period
        self.fixed_start_fraction = task.fixed_start_fraction
        self.start_focus: StartFocus | None = None  # none: draws what a task without it does
        self.lateral_jitter, self.yaw_jitter = task.lateral_jitter, task.yaw_jitter
        self.range_noise = task.range_noise
        self.friction_range, self.motor_gain_range = task.friction_range, task.motor_gain_range
        self.d_max, self.v_max = task.d_max, task.v_max
        self.rewards = dict(task.rewards)
        self.stall_time = task.stall_time
        self._length = self.track.length
        self._cp_s = self.track.checkpoint_s
        self._cp_xy = self.track.checkpoints
        m = self._n_cp = len(self._cp_s)
        self._rows = np.arange(n)
        # The float state, the reward terms and the checkpoint lookups, one block (rows:
        # _FLOATS, TERMS, then cp_ahead at next and at next - 1), so one read gets a step's
        # inputs and one store puts its results: for one car one ``tolist``, and plain
        # Python floats from there on. The reported rows (_REPORTED) come first.
        self._f = np.zeros((_N_STORED + 2, n))
        self._reported = self._f[: len(_REPORTED)]
        (self.s, self.start_s, self.max_progress, self.progress, self.elapsed, self.speed,
         self.goal_progress, self.progress_mark, self.last_progress_time, self.prev_x,
         self.prev_y, self.start_time, self.prev_time) = self._f[:_N_FLOATS]  # fmt: skip
        self.terms = self._f[_N_FLOATS:_N_STORED]
        self._flags = np.zeros((3, n), dtype=bool)
        self.goal, self.collision, self.stalled = self._flags
        f = np.zeros
        self.episodes = np.zeros(n, dtype=int)
        self.next = np.zeros(n, dtype=int)  # index into each car's checkpoint order
        self.cp_order = np.zeros((n, m), dtype=int)
        self.cp_ahead = np.zeros((n, m))  # unwrapped progress at which each is passed
        self._cp_ahead_list = [[0.0] * m for _ in range(n)]  # its rows as Python floats
        # cp_ahead at next (inf past the last) and at next - 1 (-inf before the first), and
        # the next checkpoint's index and position (the last one past the last).
        self._next_ahead, self._last_ahead = self._f[_N_STORED:]
        self._next_cp = np.zeros(n, dtype=int)
        self._next_x, self._next_y = f(n), f(n)
        self.start_pose = [self.track.start_pose(0.0)] * n

    # ------------------------------------------------------------------ episode start
    def draw_start(self, i: int) -> tuple[float, float, float]:
        """Car ``i``'s start pose for its next episode (counts the episode).

        Dynamic start: every ``start_period`` episodes, arc length uniform on the loop (the
        fixed start instead with probability ``fixed_start_fraction``), then the lateral and
        heading jitter; the start is held in between. Fixed start: the jitter only.
        """
        random, track = self.random[i], self.track
        if self.dynamic_start:
            if self.episodes[i] % self.start_period == 0:
                s = random.uniform(0.0, track.length)
                if self.fixed_start_fraction and random.uniform() < self.fixed_start_fraction:
                    s = 0.0
                if self.start_focus is not None:
                    s = self.start_focus.draw(random, s, track.length)
                lateral = random.uniform(-self.lateral_jitter, self.lateral_jitter)
                yaw = random.uniform(-self.yaw_jitter, self.yaw_jitter)
                self.start_pose[i] = track.start_pose(s, lateral, yaw)
                self.start_s[i] = s
        else:
            self.start_s[i] = 0.0
            lateral = random.uniform(-self.lateral_jitter, self.lateral_jitter)
            yaw = random.uniform(-self.yaw_jitter, self.yaw_jitter)
            self.start_pose[i] = track.start_pose(0.0, lateral, yaw)
        self.episodes[i] += 1
        return self.start_pose[i]

    def set_start_focus(self, arcs, share, lead, spread) -> None:
        """Moves a share of every car's later dynamic start draws just before ``arcs``
        (:func:`mjdrive.start_focus.make_start_focus`; share 0 or no arcs: none)."""
        focus = make_start_focus(arcs, share, lead, spread, self._length, self.dynamic_start)
        self.start_focus = focus

    def begin_episode(self, i: int, time: float) -> None:
        """Car ``i``'s episode bookkeeping at its start (before the first :meth:`after_step`).

        Progress counts from the drawn arc length, not a projection of the jittered pose:
        near a polyline vertex a projection can land just behind the start and put a one-lap
        goal 1 cm ahead.
        """
        s = float(self.start_s[i])
        length = self._length
        self.s[i] = s
        self.progress[i] = self.max_progress[i] = 0.0
        # Next checkpoint: the first one strictly ahead of the start.
        ahead = (self._cp_s - s) % length
        ahead[ahead < 1e-6] = length
        order = np.argsort(ahead)
        self.cp_order[i] = order
        self.cp_ahead[i] = ahead[order]
        self._cp_ahead_list[i] = self.cp_ahead[i].tolist()
        self.next[i] = 0
        self._set_next(np.array([i]))
        self.goal_progress[i] = (self.track.goal_s - s) % length or length
        self.prev_x[i], self.prev_y[i] = self.start_pose[i][:2]
        self.speed[i] = 0.0
        self.last_progress_time[i] = self.progress_mark[i] = 0.0
        self._flags[:, i] = False
        self.elapsed[i] = 0.0
        self.start_time[i] = self.prev_time[i] = time
        self.terms[:, i] = 0.0

    def start_state(self, i: int) -> dict:
        """Car ``i``'s episode counter and held start, for ``get_rng_state`` (resume)."""
        return {
            "episodes": int(self.episodes[i]),
            "start": [float(self.start_s[i]), *map(float, self.start_pose[i])],
        }

    def set_start_state(self, i: int, episodes: int | None, start) -> None:
        """Restores :meth:`start_state` (``None``: leave that part as it is)."""
        if episodes is not None:
            self.episodes[i] = episodes
        if start is not None:
            self.start_s[i], *pose = start
            self.start_pose[i] = tuple(pose)

    def _set_next(self, cars: np.ndarray) -> None:
        """Refreshes the checkpoint lookups of ``cars`` after their ``next`` changed."""
        nxt, m = self.next[cars], self._n_cp
        at = np.minimum(nxt, m - 1)
        ahead = self.cp_ahead[cars, at]
        last = self.cp_ahead[cars, np.maximum(nxt - 1, 0)]
        self._next_ahead[cars] = np.where(nxt < m, ahead, np.inf)
        self._last_ahead[cars] = np.where(nxt > 0, last, -np.inf)
        cp = self.cp_order[cars, at]
        self._next_cp[cars] = cp
        self._next_x[cars], self._next_y[cars] = self._cp_xy[cp].T

    # ------------------------------------------------------------------ stepping
    def after_step(self, time, x, y, hit_wall, diverged, rows=slice(None)) -> None:
        """Advances progress, checkpoints and reward terms of the cars ``rows`` by one
        control step.

        Args:
            time: Sim time of those cars after the step.
            x: Car x after the step (m).
            y: Car y after the step (m).
            hit_wall: Any wall contact during the step.
            diverged: The physics went bad (the pose means nothing then).
            rows: The cars: a slice or an index array (the arguments are ``(n,)`` arrays),
                or one car's int index (the arguments are scalars; how the single env runs,
                without numpy's per-call cost on one-element arrays).

        A diverged car makes no progress and pays only r_time (its episode ends): it is
        computed as if valid, then patched back before anything is stored.

        Why one function: it is the hot path of every control step (the single env runs it
        once per step per car, the vector env once for all cars), and it is one pass over the
        cars' state: the state's views are read first and stored back once at the end, and
        each term needs the ones before it (progress, checkpoints, stall, collision). Split,
        the parts would hand a dozen arrays to each other and add calls to every step.
        """
        r, one = self.rewards, _one(rows)
        f, flags = self._f[:, rows], self._flags[:, rows]
        if one:  # one car: Python floats and bools from here on
            f, flags = f.tolist(), flags.tolist()
        # For a slice of cars these are views: read only before the stores at the end (the
        # lookups: before _set_next).
        (s_old, start_s, max_before, before, _, _, goal_progress, mark_old, last_time, prev_x,
         prev_y, start_time, prev_time, *_, next_ahead, last) = f  # fmt: skip
        goal_old, collision_old, stalled_old = flags
        dt = time - prev_time
        dt = _where(dt > 1e-9, dt, 1e-9)
        elapsed = time - start_time
        speed = map_float(math.hypot, x - prev_x, y - prev_y) / dt  # eq. 5, from the pose
        x_new, y_new = x, y  # the next step's speed is measured from them, valid or not
        all_valid = not _any(diverged)
        valid = True
        if not all_valid:
            with np.errstate(invalid="ignore"):
                valid = np.logical_not(diverged) & np.isfinite(x + y)
            x, y = _where(valid, x, 0.0), _where(valid, y, 0.0)
        s_new = self._project(x, y, s_old)
        length = self._length
        d = (s_new - s_old) % length
        ds = _where(d > length / 2, d - length, d)  # the shorter way around the loop
        if not all_valid:  # diverged: no progress, no reward terms but r_time
            s_new, ds = _where(valid, s_new, s_old), _where(valid, ds, 0.0)
        progress = before + ds
        r_rev = _where(ds < -BACKWARD_TOLERANCE, 0.0 + r["backward_penalty"], 0.0)
        # Re-crossing the last passed checkpoint backwards.
        recross = (before >= last) & (last > progress)
        if _any(recross):
            r_rev = _where(recross, r_rev + r["recross_penalty"], r_rev)
        # New checkpoints (passed for the first time this episode): one checkpoint per pass
        # for all cars at once; rarely more than the check.
        r_cp = 0.0
        adv = progress >= next_ahead
        if _any(adv):
            cars, nxt, m = self._rows[rows], self.next[rows], self._n_cp
            while _any(adv):
                cand = self.cp_ahead[cars, np.minimum(nxt, m - 1)]
                pay = adv & (cand > max_before)
                r_cp = _where(pay, r_cp + r["checkpoint_reward"], r_cp)
                nxt = nxt + adv
                adv = (nxt < m) & (progress >= self.cp_ahead[cars, np.minimum(nxt, m - 1)])
            self.next[cars] = nxt
            self._set_next(cars)
        max_progress = _where(progress > max_before, progress, max_before)
        # The stall clock restarts at each new metre of forward progress.
        mark = max_progress >= mark_old + STALL_DISTANCE
        last_time = _where(mark, elapsed, last_time)
        goal_now = progress >= goal_progress
        goal = goal_old | goal_now
        r_goal = _where(goal_now, r["goal_reward"], 0.0)
        hit = hit_wall & valid
        r_col = _where(hit, r["collision_penalty"], 0.0)
        stalled = stalled_old
        if self.stall_time:
            stall = (elapsed - last_time > self.stall_time) & _not(hit | goal)
            if not all_valid:
                stall &= valid
            r_col = _where(stall, r["stall_penalty"], r_col)
            stalled = stalled | stall
        mark = _where(mark, max_progress, mark_old)
        floats = (s_new, start_s, max_progress, progress, elapsed, speed, goal_progress, mark,
                  last_time, x_new, y_new, start_time, time)  # fmt: skip
        self._flags[:, rows] = (goal, collision_old | hit, stalled)
        if one:  # the floats and the terms in one store
            self._f[:_N_STORED, rows] = (*floats, r_goal, r_col, r_cp, r_rev, r["time_penalty"])
        else:  # some terms may be scalars for all cars
            self._f[:_N_FLOATS, rows] = floats
            terms = self.terms
            terms[0, rows], terms[1, rows], terms[2, rows] = r_goal, r_col, r_cp
            terms[3, rows], terms[4, rows] = r_rev, r["time_penalty"]

    def _project(self, x, y, s_hint):
        """Arc lengths of the cars' positions (``Track.project`` near the hint)."""
        if not isinstance(x, np.ndarray):
            return self.track.project(x, y, s_hint=s_hint)[0]
        if len(x) <= _SCALAR_PROJECT:
            project = self.track.project
            hints = s_hint.tolist()
            return np.array(
                [
                    project(a, b, s_hint=h)[0]
                    for a, b, h in zip(x.tolist(), y.tolist(), hints, strict=True)
                ]
            )
        return self.track.project_batch(x, y, s_hint)[0]

    def reward(self, rows=slice(None)):
        """Rewards of the last step: the terms summed in :data:`TERMS` order (a float for an
        int ``rows``)."""
        t = self.terms[:, rows]
        if _one(rows):
            t = t.tolist()  # the same float64 sums, without numpy scalars
        return 0.0 + t[0] + t[1] + t[2] + t[3] + t[4]

    def terminal(self, diverged, rows=slice(None)):
        """Episode ends (collision, stall, divergence or goal), the time limit aside."""
        flags = self._flags[:, rows]
        goal, collision, stalled = flags.tolist() if _one(rows) else flags
        return goal | collision | stalled | diverged

    # ------------------------------------------------------------------ observation, info
    def state(self, ranges, x, y, yaw, rows=slice(None)) -> np.ndarray:
        """``(n, 10)`` float32 states S_t (eq. 4-8, :func:`mjdrive.observation.state`) of
        the cars ``rows`` (``(10,)`` for an int ``rows``).

        Args:
            ranges: ``(n, 8)`` rangefinder readings (m; -1 = no wall in sight); noised in
                place when ``range_noise`` is set (pass a copy).
            x, y, yaw: The car pose.
        """
        if self.range_noise:
            cars = np.atleast_1d(self._rows[rows])
            for row, i in zip(ranges.reshape(len(cars), N_RAYS), cars, strict=True):
                hit = row >= 0
                row[hit] += self.random[i].normal(0.0, self.range_noise, size=int(hit.sum()))
                row[hit] = np.maximum(row[hit], 0.0)
        cx, cy, speed = self._next_x[rows], self._next_y[rows], self.speed[rows]
        if _one(rows):  # one car's Python floats
            cx, cy, speed = float(cx), float(cy), float(speed)
        return observation.state(ranges, x, y, yaw, cx, cy, speed, self.d_max, self.v_max)

    def diagnostics(self, x, y, yaw, diverged, rows=slice(None)) -> dict:
        """The info keys (:data:`DIAGNOSTICS`) of the cars ``rows``: fresh ``(n,)`` arrays
        (views of a few fresh blocks, so nothing aliases the live state), or Python scalars
        for an int ``rows``."""
        checkpoint = self._next_cp[rows]
        if _one(rows):  # one read of the float block: the reported rows and the terms
            f = self._f[:, rows].tolist()
            reported, terms = f[: len(_REPORTED)], f[_N_FLOATS:_N_STORED]
            flags = self._flags[:, rows].tolist()
            # The checkpoints passed, those at or below the distance (max_progress, never
            # NaN): a binary search in the car's sorted cp_ahead (begin_episode), not a
            # comparison with each; on its Python floats, where numpy's searchsorted costs
            # a conversion of the key per call.
            passed = bisect.bisect_right(self._cp_ahead_list[rows], reported[2])
            checkpoint, diverged = int(checkpoint), bool(diverged)
        else:
            passed = (self.cp_ahead[rows] <= self.max_progress[rows][..., None]).sum(axis=-1)
            reported, flags = self._reported[:, rows].copy(), self._flags[:, rows].copy()
            terms = self.terms[:, rows].copy()
            checkpoint, diverged = checkpoint.copy(), np.array(diverged, dtype=bool)
            x, y, yaw = np.array((x, y, yaw))
        arc, start, distance, progress, sim_time, speed = reported
        goal, collision, stalled = flags
        values = (arc, start, distance, progress, checkpoint, passed, collision, stalled, goal,
                  diverged, sim_time, speed, x, y, yaw, *terms)  # fmt: skip
        return dict(zip(DIAGNOSTICS, values, strict=True))

"""The ``track`` task of N cars in numpy: progress, checkpoints, reward terms, ends, state.

A line-by-line batch of ``mjdrive.suite.track.TrackTask``: every per-step operation is the
scalar one applied elementwise in the same order (``math`` for the transcendental
functions, see :func:`mjdrive.vector.physics.map_float`), so each car gets the single env's
numbers bit for bit. Only the per-episode start (random draws, checkpoint order) runs car
by car; it happens once an episode.
"""

from __future__ import annotations

import math

import numpy as np

from mjdrive.suite.track import BACKWARD_TOLERANCE, STALL_DISTANCE, TrackTask
from mjdrive.vector.physics import BatchPhysics, map_float

#: The reward terms of eq. 2, in the order the single env sums them.
TERMS = ("r_goal", "r_col", "r_cp", "r_rev", "r_time")
#: Diagnostics keys, in the single env's order (``TrackTask._update_diagnostics``).
DIAGNOSTICS = (
    "arc_length", "start_arc_length", "distance", "progress", "checkpoint",
    "checkpoints_passed", "collision", "stalled", "goal", "diverged", "sim_time", "speed",
    "x", "y", "yaw", *TERMS,
)  # fmt: skip


class BatchTask:
    """The per-car bookkeeping of N ``TrackTask`` episodes, as ``(N,)`` arrays.

    Args:
        task: A configured single ``TrackTask`` (from ``mjdrive.suite.load``); its settings
            (track, start protocol, jitter, reward magnitudes, stall, noise, ``d_max``,
            ``v_max``) are read, its state is not used.
        randoms: One ``np.random.RandomState`` per car (starts, jitter, noise, domain
            randomisation draws), used exactly where the single task uses its own.

    The per-step cost is a fixed number of numpy calls whatever N is, so it is kept small:
    the state the diagnostics report lives in one ``(6, N)`` block (one copy per step), and
    each car's next and last checkpoint are kept at hand instead of looked up every step.
    """

    def __init__(self, task: TrackTask, randoms: list[np.random.RandomState]):
        n = len(randoms)
        self.random = randoms
        self.track = task.track
        self.dynamic_start = task.dynamic_start
        self.start_period = task.start_period
        self.fixed_start_fraction = task.fixed_start_fraction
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
        # Reported state, one block: arc_length, start_arc_length, distance, progress,
        # sim_time, speed (the order of _REPORTED).
        self._reported = np.zeros((len(_REPORTED), n))
        (self.s, self.start_s, self.max_progress, self.progress, self.elapsed,
         self.speed) = self._reported  # fmt: skip
        self._flags = np.zeros((3, n), dtype=bool)
        self.goal, self.collision, self.stalled = self._flags
        f = np.zeros
        self.goal_progress, self.progress_mark, self.last_progress_time = f(n), f(n), f(n)
        self.prev_x, self.prev_y, self.start_time, self.prev_time = f(n), f(n), f(n), f(n)
        self.episodes = np.zeros(n, dtype=int)
        self.next = np.zeros(n, dtype=int)  # index into each car's checkpoint order
        self.cp_order = np.zeros((n, m), dtype=int)
        self.cp_ahead = np.zeros((n, m))  # unwrapped progress at which each is passed
        # cp_ahead at next (inf past the last) and at next - 1 (-inf before the first), and
        # the next checkpoint's index and position (the last one past the last).
        self._next_ahead, self._last_ahead = f(n), f(n)
        self._next_cp = np.zeros(n, dtype=int)
        self._next_x, self._next_y = f(n), f(n)
        self.terms = np.zeros((len(TERMS), n))
        self._start_pose = [self.track.start_pose(0.0)] * n

    # ------------------------------------------------------------------ episode start
    def draw_start(self, i: int) -> tuple[float, float, float]:
        """Car ``i``'s start pose, drawn as ``TrackTask.initialize_episode`` draws it."""
        random, track = self.random[i], self.track
        if self.dynamic_start:
            if self.episodes[i] % self.start_period == 0:
                s = random.uniform(0.0, track.length)
                if self.fixed_start_fraction and random.uniform() < self.fixed_start_fraction:
                    s = 0.0
                lateral = random.uniform(-self.lateral_jitter, self.lateral_jitter)
                yaw = random.uniform(-self.yaw_jitter, self.yaw_jitter)
                self._start_pose[i] = track.start_pose(s, lateral, yaw)
                self.start_s[i] = s
        else:
            self.start_s[i] = 0.0
            lateral = random.uniform(-self.lateral_jitter, self.lateral_jitter)
            yaw = random.uniform(-self.yaw_jitter, self.yaw_jitter)
            self._start_pose[i] = track.start_pose(0.0, lateral, yaw)
        self.episodes[i] += 1
        return self._start_pose[i]

    def begin_episode(self, i: int, time: float) -> None:
        """Car ``i``'s episode bookkeeping at its start (before the first ``after_step``)."""
        s = float(self.start_s[i])
        length = self._length
        self.s[i] = s
        self.progress[i] = self.max_progress[i] = 0.0
        ahead = (self._cp_s - s) % length
        ahead[ahead < 1e-6] = length
        order = np.argsort(ahead)
        self.cp_order[i] = order
        self.cp_ahead[i] = ahead[order]
        self.next[i] = 0
        self._set_next(np.array([i]))
        self.goal_progress[i] = (self.track.goal_s - s) % length or length
        self.prev_x[i], self.prev_y[i] = self._start_pose[i][:2]
        self.speed[i] = 0.0
        self.last_progress_time[i] = self.progress_mark[i] = 0.0
        self._flags[:, i] = False
        self.elapsed[i] = 0.0
        self.start_time[i] = self.prev_time[i] = time
        self.terms[:, i] = 0.0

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
    def after_step(self, ph: BatchPhysics, rows=slice(None)) -> None:
        """``TrackTask.after_step`` for the cars ``rows`` (a slice or index array).

        Computed as if every car's physics were valid; the rare diverged car (the single
        task returns early for it) is patched back to "no progress" before anything is
        stored.
        """
        r = self.rewards
        now = ph.time[rows]
        dt = np.maximum(now - self.prev_time[rows], 1e-9)
        self.prev_time[rows] = now
        elapsed = now - self.start_time[rows]
        self.elapsed[rows] = elapsed
        x, y = ph.x[rows], ph.y[rows]
        self.speed[rows] = map_float(math.hypot, x - self.prev_x[rows], y - self.prev_y[rows]) / dt
        self.prev_x[rows], self.prev_y[rows] = x, y
        terms = np.zeros((len(TERMS), len(now)))
        terms[4] = r["time_penalty"]
        valid = ~ph.diverged[rows]  # not diverged: qpos is finite (BatchPhysics.step)
        all_valid = bool(valid.all())
        if not all_valid:
            with np.errstate(invalid="ignore"):
                valid &= np.isfinite(x + y)
        if not all_valid:
            x, y = np.where(valid, x, 0.0), np.where(valid, y, 0.0)
        s_old = self.s[rows].copy()
        s_new = self.track.project_batch(x, y, s_old)[0]
        length = self._length
        d = np.mod(s_new - s_old, length)
        ds = np.where(d > length / 2, d - length, d)
        before = self.progress[rows].copy()
        if not all_valid:  # diverged: no progress, no reward terms but r_time
            s_new, ds = np.where(valid, s_new, s_old), np.where(valid, ds, 0.0)
        progress = before + ds
        terms[3] = np.where(ds < -BACKWARD_TOLERANCE, 0.0 + r["backward_penalty"], 0.0)
        # Re-crossing the last passed checkpoint backwards.
        last = self._last_ahead[rows]
        recross = (before >= last) & (last > progress)
        if recross.any():
            terms[3] = np.where(recross, terms[3] + r["recross_penalty"], terms[3])
        # New checkpoints (passed for the first time this episode): the single task's while
        # loop, one checkpoint per pass for all cars at once; rarely more than the check.
        max_before = self.max_progress[rows].copy()
        adv = progress >= self._next_ahead[rows]
        if adv.any():
            cars = self._rows[rows]
            nxt = self.next[rows]
            ahead, m = self.cp_ahead[rows], self._n_cp
            ar = np.arange(len(nxt))
            while adv.any():
                cand = ahead[ar, np.minimum(nxt, m - 1)]
                pay = adv & (cand > max_before)
                terms[2] = np.where(pay, terms[2] + r["checkpoint_reward"], terms[2])
                nxt = nxt + adv
                adv = (nxt < m) & (progress >= ahead[ar, np.minimum(nxt, m - 1)])
            self.next[cars] = nxt
            self._set_next(cars)
        max_progress = np.where(progress > max_before, progress, max_before)
        mark_old = self.progress_mark[rows]
        mark = max_progress >= mark_old + STALL_DISTANCE
        last_time = np.where(mark, elapsed, self.last_progress_time[rows])
        goal_now = progress >= self.goal_progress[rows]
        goal = self.goal[rows] | goal_now
        terms[0] = np.where(goal_now, r["goal_reward"], 0.0)
        hit = ph.hit_wall[rows] & valid
        terms[1] = np.where(hit, r["collision_penalty"], 0.0)
        if self.stall_time:
            stall = ~(hit | goal) & (elapsed - last_time > self.stall_time)
            if not all_valid:
                stall &= valid
            terms[1] = np.where(stall, r["stall_penalty"], terms[1])
            self.stalled[rows] |= stall
        self.collision[rows] |= hit
        self.goal[rows] = goal
        self.s[rows] = s_new
        self.progress[rows] = progress
        self.max_progress[rows] = max_progress
        self.progress_mark[rows] = np.where(mark, max_progress, mark_old)
        self.last_progress_time[rows] = last_time
        self.terms[:, rows] = terms

    def reward(self) -> np.ndarray:
        """``(N,)`` rewards of the last step: the terms summed in the single env's order."""
        t = self.terms
        return 0.0 + t[0] + t[1] + t[2] + t[3] + t[4]

    def terminal(self, ph: BatchPhysics) -> np.ndarray:
        """``(N,)`` episode ends (collision, stall, divergence or goal), time limit aside."""
        return self._flags.any(axis=0) | ph.diverged

    # ------------------------------------------------------------------ observation, info
    def state(self, ph: BatchPhysics, rows=slice(None)) -> np.ndarray:
        """``(len(rows), 10)`` float32 states S_t of the cars ``rows`` (``TrackTask.state``)."""
        ranges = ph.ranges[rows].copy()
        if self.range_noise:
            for k, i in enumerate(self._rows[rows]):
                row = ranges[k]
                hit = row >= 0
                row[hit] += self.random[i].normal(0.0, self.range_noise, size=int(hit.sum()))
                row[hit] = np.maximum(row[hit], 0.0)
        x, y, yaw = ph.x[rows], ph.y[rows], ph.yaw[rows]
        cx, cy = self._next_x[rows], self._next_y[rows]
        out = np.empty((len(x), 10), dtype=np.float32)
        with np.errstate(invalid="ignore"):
            heading = map_float(math.atan2, cy - y, cx - x)
            err = np.mod(yaw - heading + math.pi, 2 * math.pi) - math.pi  # eq. 7
            rays = out[:, :8]
            rays[:] = ranges
            rays[(ranges < 0) | (ranges > self.d_max)] = self.d_max  # a miss reads d_max
            rays *= 1.0 / self.d_max
            np.minimum(rays, 1.0, out=rays)  # as TrackTask.state: 1 + 1 ulp rounds back to 1
            v = self.speed[rows] / self.v_max
            out[:, 8] = np.where(1.0 < v, 1.0, v)
            out[:, 9] = np.where(err == -math.pi, math.pi, err)
            bad = ~np.isfinite(out)
        if bad.any():
            out[bad] = 0.0
        return out

    def diagnostics(self, ph: BatchPhysics, rows=slice(None)) -> dict[str, np.ndarray]:
        """The single env's ``info`` keys as fresh ``(len(rows),)`` arrays (views of a few
        fresh blocks, so nothing aliases the live state)."""
        reported = self._reported[:, rows].copy()
        flags = self._flags[:, rows].copy()
        terms = self.terms[:, rows].copy()
        pose = np.array((ph.x[rows], ph.y[rows], ph.yaw[rows]))
        passed = (self.cp_ahead[rows] <= self.max_progress[rows, None]).sum(axis=1)
        out = dict(zip(_REPORTED, reported, strict=True))
        out.update(
            checkpoint=self._next_cp[rows].copy(),
            checkpoints_passed=passed,
            goal=flags[0],
            collision=flags[1],
            stalled=flags[2],
            diverged=ph.diverged[rows].copy(),
            x=pose[0],
            y=pose[1],
            yaw=pose[2],
        )
        out.update(zip(TERMS, terms, strict=True))
        return {key: out[key] for key in DIAGNOSTICS}


#: The rows of ``BatchTask._reported``, by their diagnostics name.
_REPORTED = ("arc_length", "start_arc_length", "distance", "progress", "sim_time", "speed")

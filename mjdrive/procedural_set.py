"""The procedural track splits: which generator seeds make a split's tracks, and a cache.

A :class:`TrackSet` is ``num_tracks`` tracks of one split, all made by
:func:`mjdrive.procedural.generate_track` with the same length, width and difficulty: track
``i`` of ``"train"`` from seed ``mjdrive.seeds.PROCGEN_TRAIN + i`` (0, 1, 2, ...), of
``"test"`` from ``mjdrive.seeds.PROCGEN_TEST + i``, so the test split never holds a training
track (the seed ranges are disjoint) and a training set of N tracks is the first N of any
larger one (Procgen's ``num_levels``). Pure numpy, no MuJoCo.
"""

from __future__ import annotations

import dataclasses
import functools

from mjdrive import checks, procedural, seeds
from mjdrive.centerline import Track
from mjdrive.track_validation import DEFAULT_WIDTH

__all__ = ["DEFAULT_NUM_TRACKS", "SPLITS", "TRACK_CACHE_SIZE", "TrackSet", "split_seed"]

#: The splits and the generator seed of each one's track 0.
SPLITS = {"train": seeds.PROCGEN_TRAIN, "test": seeds.PROCGEN_TEST}
DEFAULT_NUM_TRACKS = 100
#: Generated tracks (centerline geometry, ~0.1 s each to make) kept in memory, all sets
#: together; a track past it is generated again when asked for.
TRACK_CACHE_SIZE = 512


def split_seed(split: str, index: int) -> int:
    """The generator seed of track ``index`` of ``split``.

    Raises:
        ValueError: an unknown split or an index outside ``[0, PROCGEN_SPLIT_SIZE)``.
    """
    checks.choice("split", split, tuple(SPLITS))
    index = checks.integer("track index", index, minimum=0)
    if index >= seeds.PROCGEN_SPLIT_SIZE:
        raise ValueError(
            f"track index must be < {seeds.PROCGEN_SPLIT_SIZE} (a split's size), got {index}"
        )
    return SPLITS[split] + index


@dataclasses.dataclass(frozen=True)
class TrackSet:
    """``num_tracks`` procedural tracks of one split.

    Args:
        split: ``"train"`` or ``"test"``.
        num_tracks: How many (>= 1): tracks ``0 .. num_tracks - 1`` of the split.
        length: Loop length of each (m; :func:`mjdrive.procedural.generate_track`).
        width: Corridor width (m).
        difficulty: 0 (easy) .. 1 (hard), or ``"easy"`` / ``"medium"`` / ``"hard"``.

    Raises:
        ValueError: a bad argument, naming it and what it takes.
    """

    split: str = "train"
    num_tracks: int = DEFAULT_NUM_TRACKS
    length: float = procedural.DEFAULT_LENGTH
    width: float = DEFAULT_WIDTH
    difficulty: float | str = procedural.DEFAULT_DIFFICULTY

    def __post_init__(self):
        checks.choice("split", self.split, tuple(SPLITS))
        n = checks.integer("num_tracks (tracks in the set)", self.num_tracks, minimum=1)
        if n > seeds.PROCGEN_SPLIT_SIZE:
            raise ValueError(f"num_tracks must be <= {seeds.PROCGEN_SPLIT_SIZE}, got {n}")
        object.__setattr__(self, "difficulty", procedural.difficulty_value(self.difficulty))
        procedural.settings(self.difficulty, self.width)  # checks the width
        length = checks.real("length (m)", self.length, positive=True)
        if not procedural.MIN_LENGTH <= length <= procedural.MAX_LENGTH:
            raise ValueError(
                f"length must be a loop length in metres in [{procedural.MIN_LENGTH:g}, "
                f"{procedural.MAX_LENGTH:g}], got {self.length!r}"
            )
        object.__setattr__(self, "length", length)
        object.__setattr__(self, "width", float(self.width))

    def __len__(self) -> int:
        return self.num_tracks

    def seed(self, index: int) -> int:
        """The generator seed of track ``index`` (0 .. num_tracks - 1)."""
        if not 0 <= index < self.num_tracks:
            raise IndexError(f"track index {index} is outside 0..{self.num_tracks - 1}")
        return split_seed(self.split, index)

    def track(self, index: int) -> Track:
        """Track ``index`` of the set (generated once, then cached)."""
        return _track(self.seed(index), self.length, self.width, self.difficulty)

    def seeds(self) -> list[int]:
        """Every track's generator seed, in index order."""
        return [self.seed(i) for i in range(self.num_tracks)]


@functools.lru_cache(maxsize=TRACK_CACHE_SIZE)
def _track(seed: int, length: float, width: float, difficulty: float) -> Track:
    return procedural.generate_track(seed, length=length, width=width, difficulty=difficulty)

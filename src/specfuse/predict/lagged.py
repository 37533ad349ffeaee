"""Lagged bin means of a multichannel tick stream, read from a ring of running sums.

A :class:`LagLayout` names bins back in time from an alignment tick: bin ``i`` holds the
``widths[i]`` ticks ending ``starts[i]`` ticks before it (``starts[0] = 0``: the newest bin ends
on the alignment tick itself). :func:`geometric_layout` builds the layout the Wiener predictor
uses: a few bins at each width, the width doubling from octave to octave, so the recent past
is seen finely and the older past coarsely (the optimal linear predictor's weights are smooth
in lag far back; see docs/decisions/0010-deck-predictor-at-the-bound.md).

:class:`TickHistory` keeps, per channel, the running sum of the finite samples and their
count; the mean of any bin is then two gathers and a difference, whatever its width, so
features can be aligned to any tick (not only to bin boundaries) at the same cost.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class LagLayout:
    """Bins back from an alignment tick: ``starts`` (ticks before it to a bin's newest tick) and ``widths`` (ticks)."""

    starts: np.ndarray
    widths: np.ndarray

    @property
    def span(self) -> int:
        """Ticks from the oldest bin's first tick to the alignment tick, inclusive."""
        return int(self.starts[-1] + self.widths[-1])

    @property
    def size(self) -> int:
        return int(self.starts.size)


def geometric_layout(dt_s: float, first_width_s: float, per_octave: int, octaves: int) -> LagLayout:
    """``per_octave`` bins of width ``first_width_s * 2^o`` for ``o = 0 .. octaves - 1``, newest first.

    Widths are whole ticks of ``dt_s``, at least one, so a slow clock gets single-tick bins
    where a fast one averages.
    """
    if not (dt_s > 0.0 and first_width_s > 0.0 and per_octave >= 1 and octaves >= 1):
        raise ValueError(f"need dt_s, first_width_s > 0 and per_octave, octaves >= 1; got {dt_s}, {first_width_s}, {per_octave}, {octaves}")
    widths = np.repeat([max(1, int(round(first_width_s * 2.0**o / dt_s))) for o in range(octaves)], per_octave)
    starts = np.concatenate(([0], np.cumsum(widths)[:-1]))
    return LagLayout(starts.astype(int), widths.astype(int))


class TickHistory:
    """Ring of running sums and counts of finite samples, ``c`` channels, the last ``length`` ticks."""

    def __init__(self, n_channels: int, length: int) -> None:
        self.length = int(length)
        self.tick = -1  # index of the newest tick
        self._sum = np.zeros((self.length, n_channels))
        self._count = np.zeros((self.length, n_channels))
        self._run_sum = np.zeros(n_channels)
        self._run_count = np.zeros(n_channels)

    def push(self, z: np.ndarray, finite: np.ndarray | None = None) -> None:
        """Append one tick, ``(c,)``; NaN (or inf) is a missing sample (``finite``: ``isfinite(z)`` if known)."""
        ok = np.isfinite(z) if finite is None else finite
        self._run_sum += np.where(ok, z, 0.0)
        self._run_count += ok
        self.tick += 1
        i = self.tick % self.length
        self._sum[i] = self._run_sum
        self._count[i] = self._run_count

    def bin_means(self, at_tick: int, layout: LagLayout, channels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Means ``(bins, channels)`` of ``layout`` aligned at ``at_tick``, and the finite-sample counts.

        A bin with no finite sample has mean 0 and count 0. ``at_tick`` must be no older than
        ``length - layout.span`` ticks and the history at least ``layout.span`` ticks long.
        """
        hi = (at_tick - layout.starts) % self.length
        lo = (at_tick - layout.starts - layout.widths) % self.length
        s = self._sum[hi][:, channels] - self._sum[lo][:, channels]
        n = self._count[hi][:, channels] - self._count[lo][:, channels]
        return np.where(n > 0, s / np.maximum(n, 1.0), 0.0), n

    def gather(self, at_tick: int, starts: np.ndarray, widths: np.ndarray, channels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Means and finite counts of bins given one by one: bin ``i`` of channel ``channels[i]``,
        ``widths[i]`` ticks ending ``starts[i]`` ticks before ``at_tick`` (one gather for any layout)."""
        hi = (at_tick - starts) % self.length
        lo = (hi - widths) % self.length
        width = self._sum.shape[1]  # flat indices: one take is cheaper than a two-axis gather
        at_hi, at_lo = hi * width + channels, lo * width + channels
        sums, counts = self._sum.reshape(-1), self._count.reshape(-1)
        s = sums.take(at_hi) - sums.take(at_lo)
        n = counts.take(at_hi) - counts.take(at_lo)
        return np.where(n > 0, s / np.maximum(n, 1.0), 0.0), n

    def window_mean(self, at_tick: int, width: int, channels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Mean and finite count ``(channels,)`` of the ``width`` ticks ending at ``at_tick``."""
        hi, lo = at_tick % self.length, (at_tick - width) % self.length
        s = self._sum[hi, channels] - self._sum[lo, channels]
        n = self._count[hi, channels] - self._count[lo, channels]
        return np.where(n > 0, s / np.maximum(n, 1.0), np.nan), n

"""Piecewise-constant force profiles and their CSV files."""

from __future__ import annotations

import csv
from dataclasses import dataclass
import functools
import io
from pathlib import Path

import numpy as np

from .errors import SpecError


@dataclass(frozen=True, eq=False)
class Profile:
    """
    A zero-order-hold force profile.

    Attributes
    ----------
    sample_time : float
        Hold interval Ts (s).
    values : ndarray, shape (N,)
        Force (N) held over ``[k Ts, (k+1) Ts)``; zero after ``N Ts``.

    """

    sample_time: float
    values: np.ndarray

    def __post_init__(self) -> None:
        values = np.array(self.values, dtype=float)
        values.flags.writeable = False
        object.__setattr__(self, 'values', values)
        if not (np.isfinite(self.sample_time) and self.sample_time > 0):
            raise SpecError('profile.sample_time', 'a positive number',
                            self.sample_time)
        if values.ndim != 1 or values.size == 0 or not np.all(
                np.isfinite(values)):
            raise SpecError('profile.values', 'a non-empty list of finite '
                            'forces', values)

    @property
    def intervals(self) -> int:
        """Return the number of hold intervals N."""
        return int(self.values.size)

    @property
    def final_time(self) -> float:
        """Duration N Ts (s)."""
        return self.intervals * self.sample_time

    @property
    def times(self) -> np.ndarray:
        """Start time of each interval (s), shape (N,)."""
        return np.arange(self.intervals) * self.sample_time

    def at(self, t: float | np.ndarray) -> float | np.ndarray:
        """Force at elapsed time ``t`` (s); zero before 0 and from N Ts."""
        t = np.asarray(t, dtype=float)
        k = np.floor(t / self.sample_time + 1e-9).astype(int)
        inside = (k >= 0) & (k < self.intervals)
        out = np.where(inside, self.values[np.clip(k, 0, self.intervals - 1)],
                       0.0)
        return float(out) if out.ndim == 0 else out

    def held(self) -> 'Profile':
        """
        Return the same force signal on its longest uniform step.

        A profile held over groups of g samples (the designs above N =
        1000) is the profile of N / g intervals of g Ts: the same function
        of time, with g times fewer intervals to simulate and bound.
        Found once per profile (every evaluation of a sweep asks).
        """
        return self._held

    @functools.cached_property
    def _held(self) -> 'Profile':
        v, n = self.values, self.intervals
        for g in range(n // 2, 1, -1):
            if n % g == 0 and (v.reshape(-1, g) == v[::g, None]).all():
                return Profile(self.sample_time * g, v[::g].copy())
        return self

    def scaled(self, factor: float) -> 'Profile':
        """Return the profile with every force multiplied by ``factor``."""
        return Profile(self.sample_time, self.values * factor)

    # -- files ----------------------------------------------------------
    def to_csv(self, path: str | Path | None = None) -> str:
        """
        Write the profile as CSV and return the text.

        Rows are ``time,force`` (interval start, held force), then a last
        row at N Ts with force 0.
        """
        buf = io.StringIO()
        writer = csv.writer(buf, lineterminator='\n')
        writer.writerow(['time', 'force'])
        for t, u in zip(self.times, self.values):
            writer.writerow([repr(float(t)), repr(float(u))])
        writer.writerow([repr(self.final_time), '0.0'])
        text = buf.getvalue()
        if path is not None:
            Path(path).write_text(text)
        return text

    @classmethod
    def from_csv(cls, path: str | Path) -> 'Profile':
        """
        Read a profile written by :meth:`to_csv`.

        Hand-written files work too: uniform ``time,force`` rows, the last
        one marking the end.
        """
        key = f'profile_file {path}'
        try:
            text = Path(path).read_text()
        except OSError as exc:
            raise SpecError(key, 'a readable CSV file', str(path),
                            detail=exc.strerror) from None
        rows = [r for r in csv.reader(io.StringIO(text)) if r]
        if not rows or [c.strip() for c in rows[0]] != ['time', 'force']:
            raise SpecError(key, "a header line 'time,force'",
                            rows[0] if rows else '')
        try:
            data = np.array([[float(a), float(b)] for a, b in rows[1:]])
        except ValueError:
            raise SpecError(key, 'rows of two numbers', rows[1:3]) from None
        if data.shape[0] < 2:
            raise SpecError(key, 'at least two rows (one interval and the '
                            'end)', data.shape[0])
        t = data[:, 0]
        dt = np.diff(t)
        ts = float(np.median(dt))
        if ts <= 0 or np.abs(dt - ts).max() > 1e-6 * max(ts, 1e-12) + 1e-12:
            raise SpecError(key, 'uniformly spaced increasing times',
                            t[:5].tolist())
        if abs(t[0]) > 1e-9 * ts:
            raise SpecError(key, 'a first time of 0', float(t[0]))
        return cls(ts, data[:-1, 1])

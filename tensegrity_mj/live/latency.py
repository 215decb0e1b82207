"""Latency percentiles in bounded memory: a log-spaced histogram.

A soak of hours at 120 Hz would keep millions of latencies if each were stored; the histogram
keeps a fixed number of counters instead. Bin k covers [lo·ρ^k, lo·ρ^(k+1)) with ρ = 1 + resolution
(1 % by default, 1 µs to 100 s in 1852 bins), and a percentile is reported as the upper edge of
the bin holding the nearest-rank sample: never below the true value, at most a factor ρ above it.
The maximum is exact. Values below ``lo`` count in the first bin.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import TensegrityError


class LatencyHistogram:
    """Latencies (s) in log-spaced bins: :meth:`percentile`, :attr:`max`, :meth:`summary_ms`."""

    def __init__(self, lo: float = 1e-6, hi: float = 100.0, resolution: float = 0.01):
        if not (0 < lo < hi < math.inf and 0 < resolution < 1):
            raise TensegrityError(
                f"need 0 < lo < hi and resolution in (0, 1), got {lo!r}, {hi!r}, {resolution!r}"
            )
        self.lo, self.hi = float(lo), float(hi)
        self._log_ratio = math.log1p(resolution)
        self.ratio = 1.0 + resolution
        self.counts = np.zeros(
            int(math.ceil(math.log(hi / lo) / self._log_ratio)) + 1, dtype=np.int64
        )
        self.count = 0
        self.max = -math.inf

    def add(self, seconds: float) -> None:
        """Count one latency (s); a non-finite or negative one is refused."""
        if not (math.isfinite(seconds) and seconds >= 0):
            raise TensegrityError(f"a latency must be finite and non-negative, got {seconds!r}")
        k = 0 if seconds < self.lo else int(math.log(seconds / self.lo) / self._log_ratio) + 1
        self.counts[min(k, len(self.counts) - 1)] += 1
        self.count += 1
        self.max = max(self.max, float(seconds))

    def percentile(self, p: float) -> float | None:
        """Upper bound on the nearest-rank p-th percentile (s), p in (0, 100]; None when empty."""
        if not 0 < p <= 100:
            raise TensegrityError(f"percentile must be in (0, 100], got {p!r}")
        if self.count == 0:
            return None
        rank = max(1, math.ceil(p / 100 * self.count))
        k = int(np.searchsorted(np.cumsum(self.counts), rank))
        edge = self.lo * math.exp(k * self._log_ratio)  # upper edge of bin k (bin 0: below lo)
        return min(edge, self.max)

    def summary_ms(self) -> dict:
        """{"p50", "p99", "max"} in ms and "count" (the p's None when nothing was counted)."""
        ms = {f"p{p}": self.percentile(p) for p in (50, 99)}
        ms = {k: None if v is None else v * 1e3 for k, v in ms.items()}
        ms["max"] = self.max * 1e3 if self.count else None
        ms["count"] = self.count
        return ms

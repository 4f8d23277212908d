"""Box spaces in Gymnasium's shape (low, high, shape, dtype, sample, contains), without
depending on Gymnasium. When Gymnasium is importable, traad's environments use its own
`gymnasium.spaces.Box` instead (traad/envs.py)."""
import numpy as np


class Box:
    """The set of float arrays of `shape` with low <= x <= high elementwise."""

    def __init__(self, low, high, shape=None, dtype=np.float64, seed=None):
        self.dtype = np.dtype(dtype)
        if shape is None:
            shape = np.broadcast(np.asarray(low), np.asarray(high)).shape
        self.shape = tuple(int(n) for n in shape)
        self.low = np.broadcast_to(np.asarray(low, dtype=self.dtype), self.shape).copy()
        self.high = np.broadcast_to(np.asarray(high, dtype=self.dtype), self.shape).copy()
        if np.any(self.low > self.high):
            raise ValueError(f"Box: low > high somewhere (low={self.low}, high={self.high})")
        self._rng = np.random.default_rng(seed)

    def seed(self, seed=None):
        self._rng = np.random.default_rng(seed)
        return [seed]

    def sample(self):
        """Uniform where both bounds are finite, normal where neither is (as Gymnasium)."""
        lo, hi = self.low, self.high
        out = self._rng.standard_normal(self.shape)
        bounded = np.isfinite(lo) & np.isfinite(hi)
        out[bounded] = self._rng.uniform(lo[bounded], hi[bounded])
        return out.astype(self.dtype)

    def contains(self, x):
        x = np.asarray(x)
        return x.shape == self.shape and bool(np.all(x >= self.low) and np.all(x <= self.high))

    __contains__ = contains

    def __repr__(self):
        return f"Box({self.low.min()}, {self.high.max()}, {self.shape}, {self.dtype})"

"""The one-dimensional root finders the wheel solvers share (pure Python, a few calls per solve)."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass


@dataclass
class IllinoisBracket:
    """A bracket ``[lo, hi]`` of a root of ``f`` (``f(lo) < 0 <= f(hi)``) for the Illinois regula falsi.

    Superlinear and always bracketed: :meth:`point` is the secant point (the
    midpoint when the secant leaves the bracket), :meth:`update` keeps the
    side whose sign differs and halves the stale end's value when the same
    side moves twice in a row.
    """

    lo: float
    f_lo: float
    hi: float
    f_hi: float
    side: int = 0

    def point(self) -> float:
        mid = (self.lo * self.f_hi - self.hi * self.f_lo) / (self.f_hi - self.f_lo)
        if not self.lo < mid < self.hi:
            mid = 0.5 * (self.lo + self.hi)
        return mid

    def update(self, mid: float, f_mid: float) -> None:
        if f_mid < 0.0:
            self.lo, self.f_lo = mid, f_mid
            if self.side == -1:
                self.f_hi *= 0.5
            self.side = -1
        else:
            self.hi, self.f_hi = mid, f_mid
            if self.side == 1:
                self.f_lo *= 0.5
            self.side = 1


def bisect_increasing(f: Callable[[float], float], lo: float, hi: float, target: float) -> tuple[float, bool]:
    """``(x, reached)``: the smallest x in ``[lo, hi]`` (to 60 halvings) where the increasing ``f`` reaches ``target``.

    ``(hi, False)`` when ``f(hi)`` stays below the target, ``(lo, True)`` when ``f(lo)`` reaches it already.
    """
    if f(hi) < target:
        return hi, False
    if f(lo) >= target:
        return lo, True
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if f(mid) < target:
            lo = mid
        else:
            hi = mid
    return hi, True

"""Cost terms of the MPCs as weighted least-squares residuals on blocks of x.

Every term of the paper's approach and grasp MPCs (guide, palm, tangential
motion, velocity, acceleration, wrench, tangential model mismatch, joint load,
independent force tracking) has the form

    w-weighted || A x[cols] - b ||^2,   weights w >= 0 per residual row,

so one `Residual` type carries them all, contributes (H, c) to the program's
single quadratic cost, and evaluates its own value for the per-term cost
breakdown that every solve reports.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from coorgrasp_drake.exceptions import InvalidInput


@dataclass(frozen=True)
class Residual:
    """w-weighted || A x[cols] - b ||^2 (named, for diagnostics)."""

    name: str
    cols: np.ndarray  # indices into x
    A: np.ndarray  # (r, len(cols))
    b: np.ndarray  # (r,)
    w: np.ndarray  # (r,) non-negative row weights

    @staticmethod
    def make(name: str, cols, A, b, w) -> Residual:
        cols = np.asarray(cols, dtype=int)
        A = np.atleast_2d(np.asarray(A, dtype=float))
        b = np.asarray(b, dtype=float).reshape(-1)
        w = np.broadcast_to(np.asarray(w, dtype=float), b.shape).copy()
        if A.shape != (len(b), len(cols)):
            raise InvalidInput(
                f"cost term {name!r}: A must be ({len(b)}, {len(cols)}), got {A.shape}"
            )
        if np.any(w < 0.0) or not np.all(np.isfinite(w)):
            raise InvalidInput(f"cost term {name!r}: weights must be finite and >= 0")
        return Residual(name, cols, A, b, w)

    def value(self, x: np.ndarray) -> float:
        r = self.A @ x[self.cols] - self.b
        return float(r @ (self.w * r))


class QuadraticCostBuilder:
    """Sums residuals into 1/2 x^T H x + c^T x + constant."""

    def __init__(self, num_vars: int):
        self.H = np.zeros((num_vars, num_vars))
        self.c = np.zeros(num_vars)
        self.constant = 0.0
        self.terms: list[Residual] = []

    def add(self, term: Residual) -> None:
        if not np.any(term.w):
            return
        Aw = term.A * term.w[:, None]
        ix = np.ix_(term.cols, term.cols)
        self.H[ix] += 2.0 * term.A.T @ Aw
        self.c[term.cols] -= 2.0 * Aw.T @ term.b
        self.constant += float(term.b @ (term.w * term.b))
        self.terms.append(term)

    def add_regularization(self, weight: float) -> None:
        """A tiny Tikhonov term that makes the optimum unique (not reported)."""
        self.H[np.diag_indices_from(self.H)] += 2.0 * weight

    def breakdown(self, x: np.ndarray) -> dict[str, float]:
        out: dict[str, float] = {}
        for term in self.terms:
            out[term.name] = out.get(term.name, 0.0) + term.value(x)
        return out

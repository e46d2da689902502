"""Choosing which configurations to measure: greedy picking, then exchange passes.

Works on the candidate configurations' rows (N, rows, p) of an
:class:`~modcal_pin.planning.design.ExperimentDesign`. A set's information is the sum of its
members' ``rows^T rows``; its score is one of the observability indices of
:mod:`modcal_pin.engine.observability` (O1-O5, D: larger is better) or ``I``, the predicted model
error after calibration (``trace(W M^-1)``, the mean square error of the calibrated prediction over
the configurations ``W`` was averaged on: smaller is better).

1. Greedy: starting from the poses kept (already measured), add the candidate that raises the
   D criterion most, until ``k`` are chosen. The gain of every candidate comes from the matrix
   determinant lemma on the current inverse information: one small ``rows x rows`` determinant each.
2. Exchange: for each chosen pose in turn, try replacing it by each of the most promising
   candidates (the ``shortlist`` largest gains at the current set) and keep the best swap that
   improves the chosen criterion; repeat until a pass changes nothing. For D and I the lemma gives
   each swap's exact score; the other indices are recomputed from eigenvalues.

Information matrices are regularised by a tiny multiple of the identity (1e-9 of a pose's mean
information per direction), so that sets too small to identify everything still compare.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..engine.observability import CRITERIA, indices, schur_eigenvalues
from ..exceptions import InvalidValueError

if TYPE_CHECKING:
    from numpy.typing import ArrayLike

SELECTION_CRITERIA = (*CRITERIA, "I")
MAX_PASSES = 20


@dataclass(frozen=True)
class Selection:
    """``chosen``: indices into the candidates, in the order picked (kept poses excluded);
    ``score``: the chosen criterion's value of the set (kept poses included; ``I`` as a mean square
    error, smaller is better); ``passes``: exchange passes run; ``swaps``: poses exchanged."""

    chosen: np.ndarray
    criterion: str
    score: float
    passes: int
    swaps: int


class Selector:
    """Scores and picks sets of candidates by ``criterion``.

    ``candidate_rows`` (N, rows, p): the candidates' rows; ``n_registration``: how many leading
    coordinates are the registration (a nuisance for the robot's indices); ``weights`` (p, p): ``W``
    for the ``I`` criterion; ``kept`` (K0, rows, p): rows of poses already measured."""

    def __init__(
        self,
        candidate_rows: np.ndarray,
        n_registration: int,
        criterion: str = "D",
        weights: np.ndarray | None = None,
        kept: np.ndarray | None = None,
        shortlist: int = 64,
    ):
        if criterion not in SELECTION_CRITERIA:
            raise InvalidValueError(f"criterion {criterion!r}; allowed: {SELECTION_CRITERIA}")
        if criterion == "I" and weights is None:
            raise InvalidValueError("criterion 'I' needs the prediction weights W")
        self.candidate_rows, self.n_registration, self.criterion, self.W = (
            candidate_rows,
            n_registration,
            criterion,
            weights,
        )
        self.flat = candidate_rows.reshape(len(candidate_rows), -1, candidate_rows.shape[-1])
        self.p = candidate_rows.shape[-1]
        per_pose = float(np.einsum("nkp,nkp->", candidate_rows, candidate_rows)) / max(
            len(candidate_rows) * self.p, 1
        )
        self.base = 1e-9 * max(per_pose, 1e-300) * np.eye(self.p)
        if kept is not None and len(kept):
            flat = kept.reshape(-1, self.p)
            self.base = self.base + flat.T @ flat
        self.shortlist = shortlist

    def information(self, chosen: ArrayLike) -> np.ndarray:
        """Regularised information (p, p) of the kept poses and the candidates ``chosen``."""
        rows = self.flat[np.asarray(chosen, dtype=int)].reshape(-1, self.p)
        return self.base + rows.T @ rows

    def scores(self, M: np.ndarray) -> np.ndarray:
        """The criterion of information matrices (..., p, p), larger is better (``I`` negated)."""
        if self.criterion == "I":
            return -np.trace(self.W @ np.linalg.inv(M), axis1=-2, axis2=-1)
        lam = schur_eigenvalues(M, self.n_registration)
        if self.criterion == "D":
            return np.sum(np.log(np.maximum(lam, 1e-300)), axis=-1)
        s = np.sqrt(lam)
        batch = s.reshape(-1, s.shape[-1])
        values = [indices(row, 1).value(self.criterion) for row in batch]
        return np.array(values).reshape(s.shape[:-1])

    def gains(
        self, M: np.ndarray, criterion: str = "D", among: np.ndarray | None = None
    ) -> np.ndarray:
        """What adding each candidate (of ``among``, default all) to the set of information ``M``
        changes, exactly: the gain of log det of the robot's information (D; the registration's
        own share taken out) or the reduction of ``trace(W M^-1)`` (I), by the matrix determinant
        lemma and Woodbury's identity (one rows x rows system per candidate)."""
        rows = self.flat if among is None else self.flat[among]
        P = np.linalg.inv(M)
        q = rows.shape[1]
        C = rows @ P
        S = np.eye(q) + C @ np.swapaxes(rows, 1, 2)
        if criterion == "I":
            E = rows @ (P @ self.W @ P)
            return np.trace(np.linalg.solve(S, E @ np.swapaxes(rows, 1, 2)), axis1=1, axis2=2)
        gain = np.linalg.slogdet(S)[1]
        if self.n_registration:
            registration_rows = rows[:, :, : self.n_registration]
            S_r = np.eye(q) + registration_rows @ np.linalg.inv(
                M[: self.n_registration, : self.n_registration]
            ) @ np.swapaxes(registration_rows, 1, 2)
            gain = gain - np.linalg.slogdet(S_r)[1]
        return gain

    def _swap_scores(self, without: np.ndarray, among: np.ndarray) -> np.ndarray:
        """The criterion of the set of information ``without`` plus each candidate of ``among``."""
        if self.criterion in ("D", "I"):
            return float(self.scores(without)) + self.gains(without, self.criterion, among)
        trial = without[None] + np.einsum("nki,nkj->nij", self.flat[among], self.flat[among])
        return self.scores(trial)

    def greedy(self, k: int) -> list[int]:
        """``k`` candidates picked one by one by their D gain."""
        chosen: list[int] = []
        M = self.base.copy()
        for _ in range(k):
            gain = self.gains(M)
            gain[chosen] = -np.inf
            best = int(np.argmax(gain))
            chosen.append(best)
            rows = self.flat[best]
            M = M + rows.T @ rows
        return chosen

    def select(self, k: int) -> Selection:
        """``k`` candidates: greedy, then exchange passes on the criterion."""
        if not (isinstance(k, (int, np.integer)) and 1 <= k <= len(self.candidate_rows)):
            raise InvalidValueError(
                f"choose {k!r} poses; it must be an integer from 1 to the "
                f"{len(self.candidate_rows)} candidates"
            )
        chosen = self.greedy(k)
        M = self.information(chosen)
        score = float(self.scores(M))
        passes = swaps = 0
        changed = True
        while changed and passes < MAX_PASSES:
            passes += 1
            changed = False
            gain = self.gains(M, "I" if self.criterion == "I" else "D")
            gain[chosen] = -np.inf
            promising = np.argsort(gain)[::-1][: self.shortlist]
            promising = promising[np.isfinite(gain[promising])]
            for slot in range(k):
                rows = self.flat[chosen[slot]]
                without = M - rows.T @ rows
                values = self._swap_scores(without, promising)
                best = int(np.argmax(values))
                if values[best] > score + 1e-12 * abs(score) and promising[best] not in chosen:
                    replaced, added = chosen[slot], self.flat[promising[best]]
                    chosen[slot] = int(promising[best])
                    promising[best] = replaced
                    M, score, changed = without + added.T @ added, float(values[best]), True
                    swaps += 1
        final = -score if self.criterion == "I" else score
        return Selection(np.array(chosen), self.criterion, final, passes, swaps)

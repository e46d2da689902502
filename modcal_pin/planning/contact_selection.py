"""Choosing which touches to make: the directions the fit will identify first, then the accuracy.

A set of touches is scored lexicographically on a :class:`~modcal_pin.planning.contact_design.
ContactDesign`'s information ``M``:

1. the number of directions identified under calibrate's ``max_std`` rule (registration first,
   :func:`~modcal_pin.planning.contact_design.identified_directions`): a set that determines one
   more direction to better than ``max_std`` always wins;
2. then ``criterion``: ``D`` (the default), the largest log det of the information within the
   identified directions; ``I``, the smallest predicted FK error within them (``trace(W C)``,
   the fit's covariance ``C`` over them). Measured (benchmarks/bench_contact_planning.py), D gave
   the lower held-out residual in 5 of 6 cases and I the lower FK error in 3 of 6.

Raising log det alone can buy a few directions very well determined while others fall below the
rule: a D-optimal set then identifies fewer directions than a random one. Counting first does not.

Greedy picking adds, one at a time, the touch that raises (count, capped log det) most, where the
capped log det ``sum log(min(lambda_i, 1/max_std^2))`` of the registration's and the robot's
eigenvalues rewards raising a weak direction towards the rule and nothing beyond it. Exchange
passes then try each chosen touch against every candidate, keep the best swap by (count,
criterion), and repeat until a pass changes nothing. Targets with a minimum (a fixed point needs 3
touches) get theirs first, and no swap takes a target below it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..exceptions import InvalidValueError
from .contact_design import ContactDesign, identified_directions, spectra

CONTACT_CRITERIA = ("I", "D")
MAX_PASSES = 10
SHORTLIST = 48  # candidates scored exactly per pick or swap, by their soft-capped log det gain
CAP_FLOOR = 1e-12  # the capped log det's lowest eigenvalue, relative to the rule's


@dataclass(frozen=True)
class ContactSelection:
    """``chosen``: candidate indices in the order picked; ``count`` the directions they identify;
    ``score`` the criterion's value (``I``: predicted FK mean square [m^2]; ``D``: log det);
    ``passes`` and ``swaps`` of the exchange."""

    chosen: np.ndarray
    count: int
    score: float
    passes: int
    swaps: int


@dataclass(frozen=True)
class Reduced:
    """A design in the candidates' own identifiable coordinates (registration first): what a
    subset of them identifies lies within those, and the counts, the capped log det and the
    criterion are the same there (information ``B^T M B``). ``is_registration`` (r,),
    ``max_std``, the FK weights ``W`` (r, r)."""

    is_registration: np.ndarray
    max_std: float
    W: np.ndarray


def batch_scores(
    space: Reduced, Ms: np.ndarray, criterion: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For information matrices ``Ms`` (B, n, n): the directions identified (B,), the capped log
    det (B,) and the criterion (B,), larger better (``I`` negated)."""
    reg = np.flatnonzero(space.is_registration)
    rob = np.flatnonzero(~space.is_registration)
    s = spectra(Ms, space.is_registration, space.max_std)
    keep_r, keep_b = s.kept
    count = keep_r.sum(axis=1) + keep_b.sum(axis=1)
    rule = 1.0 / space.max_std**2 if space.max_std else 1.0
    eigenvalues = np.concatenate([s.registration, s.robot], axis=1)
    capped = np.sum(np.log(np.clip(eigenvalues, CAP_FLOOR * rule, rule)), axis=1)
    V_r, V_b = s.registration_vectors, s.robot_vectors
    n = Ms.shape[1]
    basis = np.zeros((len(Ms), n, len(reg) + len(rob)))
    basis[:, reg, : len(reg)] = V_r * keep_r[:, None, :]
    basis[:, rob, len(reg) :] = V_b * keep_b[:, None, :]
    unkept = ~np.concatenate([keep_r, keep_b], axis=1)
    inner = np.swapaxes(basis, 1, 2) @ Ms @ basis + unkept[:, :, None] * np.eye(n)
    if criterion == "D":
        logdet = np.linalg.slogdet(inner)[1]
        return count, capped, logdet
    W = space.W
    inner_W = np.swapaxes(basis, 1, 2) @ W @ basis
    value = np.trace(np.linalg.solve(inner, inner_W), axis1=1, axis2=2)
    return count, capped, -value


def _best(count: np.ndarray, secondary: np.ndarray) -> int:
    """The index best by (count, secondary)."""
    top = np.flatnonzero(count == count.max())
    return int(top[np.argmax(secondary[top])])


class ContactSelector:
    """Picks ``k`` candidates of ``design`` by ``criterion`` (:data:`CONTACT_CRITERIA`);
    ``groups`` (N,) each candidate's target and ``minimum`` {target: touches} the least a chosen
    set holds of it."""

    def __init__(
        self,
        design: ContactDesign,
        criterion: str = "D",
        groups: np.ndarray | None = None,
        minimum: dict | None = None,
    ) -> None:
        if criterion not in CONTACT_CRITERIA:
            raise InvalidValueError(f"criterion {criterion!r}; allowed: {CONTACT_CRITERIA}")
        self.design, self.criterion = design, criterion
        self.groups = np.zeros(design.size, int) if groups is None else np.asarray(groups)
        self.minimum = dict(minimum or {})
        pool = identified_directions(
            design.information(np.arange(design.size)), design.is_registration, 0.0
        )
        B = pool.basis
        self.space = Reduced(
            np.arange(B.shape[1]) < pool.registration, design.max_std, B.T @ design.fk_weights @ B
        )
        rows = design.candidate_rows @ B
        self.rows = rows
        self.outer = np.einsum("cki,ckj->cij", rows, rows)  # (N, r, r) each candidate's share
        self.rule = 1.0 / design.max_std**2 if design.max_std else 1.0

    def score(self, chosen: np.ndarray) -> tuple[int, float]:
        """(directions identified, criterion) of the set ``chosen``."""
        M = self.outer[np.asarray(chosen, dtype=int)].sum(axis=0)
        count, _, value = batch_scores(self.space, M[None], self.criterion)
        return int(count[0]), float(value[0])

    def greedy(self, k: int) -> list[int]:
        """``k`` candidates picked one by one by (count, capped log det), the minima first."""
        chosen: list[int] = []
        M = np.zeros_like(self.outer[0])
        for target, least in self.minimum.items():
            for _ in range(min(least, k - len(chosen))):
                among = np.flatnonzero(self.groups == target)
                M = self._add_best(M, chosen, among)
        while len(chosen) < k:
            M = self._add_best(M, chosen, np.arange(self.design.size))
        return chosen

    def shortlist(self, M: np.ndarray, among: np.ndarray) -> np.ndarray:
        """The :data:`SHORTLIST` candidates of ``among`` whose rows add most to ``M``'s soft-capped
        log det ``log det(M + I / max_std^2)`` (the matrix determinant lemma: one small
        determinant each): a direction already determined beyond the rule gains little."""
        if among.size <= SHORTLIST:
            return among
        P = np.linalg.inv(M + self.rule * np.eye(len(M)))
        G = self.rows[among]
        S = np.eye(G.shape[1]) + G @ P @ np.swapaxes(G, 1, 2)
        gain = np.linalg.slogdet(S)[1]
        return among[np.argsort(gain)[::-1][:SHORTLIST]]

    def _add_best(self, M: np.ndarray, chosen: list[int], among: np.ndarray) -> np.ndarray:
        among = among[~np.isin(among, chosen)]
        if not among.size:
            raise InvalidValueError("no candidate left to choose from")
        among = self.shortlist(M, among)
        count, capped, _ = batch_scores(self.space, M[None] + self.outer[among], self.criterion)
        pick = int(among[_best(count, capped)])
        chosen.append(pick)
        return M + self.outer[pick]

    def _allowed(self, chosen: list[int], slot: int, among: np.ndarray) -> np.ndarray:
        """Which candidates ``among`` may replace ``chosen[slot]`` (minima kept, none twice)."""
        target = self.groups[chosen[slot]]
        ok = ~np.isin(among, chosen)
        held = int(np.sum(self.groups[chosen] == target))
        if held - 1 < self.minimum.get(target, 0):
            ok &= self.groups[among] == target
        return ok

    def select(self, k: int) -> ContactSelection:
        """``k`` candidates: greedy, then exchange passes on (count, criterion)."""
        if not (isinstance(k, (int, np.integer)) and 1 <= k <= self.design.size):
            raise InvalidValueError(
                f"choose {k!r} touches; it must be an integer from 1 to the {self.design.size} "
                "candidates"
            )
        chosen = self.greedy(k)
        best = self.score(np.array(chosen))
        everyone = np.arange(self.design.size)
        passes = swaps = 0
        changed = True
        while changed and passes < MAX_PASSES:
            passes, changed = passes + 1, False
            for slot in range(k):
                among = everyone[self._allowed(chosen, slot, everyone)]
                without = self.outer[np.array(chosen)].sum(axis=0) - self.outer[chosen[slot]]
                among = self.shortlist(without, among)
                if not among.size:
                    continue
                count, _, value = batch_scores(
                    self.space, without[None] + self.outer[among], self.criterion
                )
                i = _best(count, value)
                trial = (int(count[i]), float(value[i]))
                if trial[0] > best[0] or (
                    trial[0] == best[0] and trial[1] > best[1] + 1e-9 * abs(best[1])
                ):
                    chosen[slot], best, changed = int(among[i]), trial, True
                    swaps += 1
        score = -best[1] if self.criterion == "I" else best[1]
        return ContactSelection(np.array(chosen), best[0], score, passes, swaps)

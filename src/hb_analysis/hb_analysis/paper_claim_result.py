"""One checked claim of the paper: its verdict and record, and what every check shares (no ROS import).

``ClaimResult`` is what each ``claim_*`` check of ``hb_analysis.paper_claims`` returns;
``PAPER_PERIOD`` is the paper's sampling interval the checks use; ``poles_text`` writes
poles the way the report shows them.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

__all__ = ["PAPER_PERIOD", "ClaimResult", "Verdict", "poles_text"]

PAPER_PERIOD = 1.0e-3
"""Sampling interval of the experiments, Section 4.2 (s)."""


class Verdict(str, enum.Enum):
    """Where a claim stands against the model."""

    HOLDS = "holds"
    FAILS = "does not hold"
    UNCHECKABLE = "cannot be checked"


@dataclass(frozen=True)
class ClaimResult:
    """One checked claim.

    Attributes:
        key: short identifier (CSV, anchors, tests).
        title: the claim in a few words.
        where: where the paper makes it.
        paper: what the paper says (its own figures).
        model: what the model gives (figures).
        verdict: holds / does not hold / cannot be checked.
        explanation: why, in a sentence or three.
        details: Markdown lines (tables, lists) with the supporting figures.
    """

    key: str
    title: str
    where: str
    paper: str
    model: str
    verdict: Verdict
    explanation: str
    details: tuple[str, ...] = field(default=())


def poles_text(poles: NDArray[np.complex128] | tuple[float, ...], digits: int = 4) -> str:
    """Poles (rad/s) as the report writes them: '-84, -3 ± 2j, 41 + 3142j', by real part, ``digits`` significant
    digits.

    A conjugate pair is written once with ±; a complex value without its conjugate (ln z / T
    of a negative real z) is written alone.
    """
    p = list(np.asarray(poles, dtype=complex))
    p.sort(key=lambda z: (z.real, z.imag))
    out = []
    while p:
        z = p.pop(0)
        if abs(z.imag) < 1e-9 * max(1.0, abs(z)):
            out.append(f"{z.real:.{digits}g}")
            continue
        mate = next((w for w in p if abs(w - z.conjugate()) < 1e-9 * max(1.0, abs(z))), None)
        if mate is not None:
            p.remove(mate)
            out.append(f"{z.real:.{digits}g} ± {abs(z.imag):.{digits}g}j")
        else:
            out.append(f"{z.real:.{digits}g} {'+' if z.imag > 0 else '-'} {abs(z.imag):.{digits}g}j")
    return ", ".join(out)

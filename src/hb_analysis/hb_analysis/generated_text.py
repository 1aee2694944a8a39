"""Is a committed generated document (docs/*.md, *.csv) still what the code gives? Words exactly, figures nearly.

The generated documents are compared with what the code computes now. Their words must be
the same; their figures only agree to the floating-point rounding of the machine: numpy and
OpenBLAS pick their kernels by CPU (AVX2 or AVX-512, FMA), so a well-conditioned figure
agrees to its printed digits or nearly, while an ill-conditioned one (near-coincident
placed poles, a loop that oscillates) can differ by percent. ``differences`` says where two
texts differ beyond a relative tolerance; ``words_differ`` compares only the words.
"""

from __future__ import annotations

import re

NUMBER = re.compile(r"[-+]?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?")


def words_differ(committed: str, generated: str) -> bool:
    """Whether the texts differ anywhere but in their figures."""
    return NUMBER.split(committed) != NUMBER.split(generated)


def differences(committed: str, generated: str, rel_tol: float) -> list[str]:
    """The figures that differ by more than ``rel_tol`` (relative to the larger), or the words if they differ.

    Returns an empty list when the texts agree; else one line per difference, for the assertion message.
    """
    if words_differ(committed, generated):
        return [f"words differ: {committed!r} against {generated!r}"]
    out = []
    for old, new in zip(NUMBER.findall(committed), NUMBER.findall(generated), strict=True):
        a, b = float(old), float(new)
        if abs(a - b) > rel_tol * max(abs(a), abs(b)):
            out.append(f"{old} committed, {new} computed (in {committed[:80]!r})")
    return out

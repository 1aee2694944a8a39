"""Ratio targets of a benchmark against its same-run baselines: printed as a table, and the exit status.

A benchmark collects one ``Target`` per row that has one, prints ``report`` at its end and exits with
``exit_status``: 1 when a target was missed (a benchmark's verdict, never part of the tests' pass/fail).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass
class Target:
    """One row's figure beside the bound it must meet."""

    row: str
    figure: str
    """what is compared, e.g. "p99 / bare ring's p99" """
    value: float
    bound: float
    at_most: bool = True
    """True: value <= bound meets it; False: value >= bound"""
    unit: str = "x"

    @property
    def met(self) -> bool:
        return self.value <= self.bound if self.at_most else self.value >= self.bound

    def line(self) -> str:
        sign = "<=" if self.at_most else ">="
        return (f"| {self.row} | {self.figure} | {self.value:.2f}{self.unit} | {sign} {self.bound:g}{self.unit} | "
                f"{'met' if self.met else 'NOT met'} |")


def report(targets: list[Target]) -> str:
    lines = ["| row | figure | value | target | |", "|---|---|---|---|---|", *(t.line() for t in targets)]
    missed = sum(not t.met for t in targets)
    lines.append(f"targets: {len(targets) - missed} of {len(targets)} met")
    return "\n".join(lines)


def exit_status(targets: list[Target]) -> int:
    return 0 if all(t.met for t in targets) else 1

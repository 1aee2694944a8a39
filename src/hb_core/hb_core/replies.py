"""Answering each stamped request once (no ROS import).

Controller and valve driver answer every message with one message of the same stamp.
A repeated stamp (the lockstep plant resending a step nobody answered) gets the
cached answer again, without running the control law or the filters twice; an older
stamp is stale and dropped.
"""

from __future__ import annotations

import enum
from typing import Generic, TypeVar

R = TypeVar("R")


class Verdict(enum.Enum):
    NEW = "new"
    REPEAT = "repeat"
    STALE = "stale"


class ReplyCache(Generic[R]):
    def __init__(self) -> None:
        self.last_stamp_ns = -1
        self.reply: R | None = None
        self.repeats = 0

    def classify(self, stamp_ns: int) -> Verdict:
        """NEW, REPEAT (then ``reply`` is the answer to send again) or STALE."""
        if stamp_ns == self.last_stamp_ns and self.reply is not None:
            self.repeats += 1
            return Verdict.REPEAT
        if stamp_ns < self.last_stamp_ns:
            return Verdict.STALE
        return Verdict.NEW

    def store(self, stamp_ns: int, reply: R) -> None:
        self.last_stamp_ns = stamp_ns
        self.reply = reply

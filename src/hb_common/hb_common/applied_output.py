"""Whether this node's output reaches the valves (no ROS import).

The hardware plant forwards valve commands only while it is active and armed; otherwise
the rig gets safe voltages, whatever the controller and the driver compute. It says
which on /rig/outputs_applied (latched). A controller or driver that went on
integrating and filtering commands nobody applies would wind up, and its first command
after re-arming would answer a history that never happened. ``AppliedOutput`` is what
they keep of that topic.
"""

from __future__ import annotations


class AppliedOutput:
    """The latest report on /rig/outputs_applied, and what follows from it."""

    def __init__(self) -> None:
        self.reported: bool | None = None
        self.changes = 0

    def report(self, applied: bool) -> None:
        """A message arrived."""
        if self.reported is not None and applied != self.reported:
            self.changes += 1
        self.reported = bool(applied)

    def applied(self, reporters: int) -> bool:
        """Is the output applied now? ``reporters``: publishers of the topic in the graph.

        Nobody reporting (the sim plant, which applies every command): applied. A reporter whose
        latched state has not arrived yet: not applied (the safe assumption).
        """
        if reporters == 0:
            return True
        return bool(self.reported)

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
    """The latest report on /rig/outputs_applied, and what follows from it.

    ``reporters`` is the number of publishers of the topic in the graph, as last looked up
    (``hb_common.applied_output_subscription`` does every ``REPORTERS_CHECK_PERIOD``, and a report
    counts as one at once): a graph query per control cycle cost the chain more than the rest of
    this check.
    """

    def __init__(self) -> None:
        self.reported: bool | None = None
        self.changes = 0
        self.reporters = 0

    def report(self, applied: bool) -> None:
        """A message arrived (so someone reports)."""
        if self.reported is not None and applied != self.reported:
            self.changes += 1
        self.reported = bool(applied)
        self.reporters = max(self.reporters, 1)

    def applied(self) -> bool:
        """Is the output applied now?

        Nobody reporting (the sim plant, which applies every command): applied. A reporter whose
        latched state has not arrived yet: not applied (the safe assumption).
        """
        if self.reporters == 0:
            return True
        return bool(self.reported)

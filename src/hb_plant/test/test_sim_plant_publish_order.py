"""The lockstep plant's order of publishes within a sample: /clock after the state, off the chain.

A node in another process takes its messages in the order sent. With /clock first, the controller's and the
driver's time-source callbacks ran before the state and the command of every step (docs/realtime.md,
"The hot path: which thread does what"). The publishers are the node's real ones; only their calls are noted.
"""

from __future__ import annotations

import rclpy
from hb_plant.sim_plant_node import SimPlant


def _note_calls(plant: SimPlant, calls: list[str]) -> None:
    for name in ("pub_load", "pub_state", "pub_pressure", "pub_clock"):
        publisher = getattr(plant, name)
        publish = publisher.publish

        def noting(msg: object, name: str = name, publish=publish) -> None:
            calls.append(name)
            publish(msg)
        publisher.publish = noting


def test_lockstep_sends_the_load_and_the_state_first_then_clock_then_the_pressures():
    rclpy.init()        # SimPlant is built in the default context, as `ros2 run` builds it
    try:
        plant = SimPlant()
        try:
            assert plant.lockstep
            calls: list[str] = []
            _note_calls(plant, calls)
            plant.publish_measurement(plant.sim.measure(), 1_000_000)
            assert calls == ["pub_load", "pub_state", "pub_clock", "pub_pressure"]
            calls.clear()
            plant.publish_measurement(plant.sim.measure(), 2_000_000, clock=False)   # composed: owed to the batch
            assert calls == ["pub_load", "pub_state", "pub_pressure"]
            plant.publish_owed_clock()
            assert calls[-1] == "pub_clock" and plant.clock_messages == 2
        finally:
            plant.destroy_node()
    finally:
        rclpy.shutdown()

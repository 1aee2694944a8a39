"""The ROS domain of a run: the one the environment sets, checked free of another graph, or one leased.

One graph per run: without ``ROS_DOMAIN_ID`` in its environment a run leases a domain no
other hbrig run on the machine holds (``hb_core.domain_lease``); on a domain it is given
it first listens for another graph (a rig node's name, a publisher on a rig topic) and
refuses to start beside one.
"""

from __future__ import annotations

import os
import sys
import time
from collections import Counter
from typing import Container, Iterable, Mapping, Sequence

import rclpy
from hb_common import topics
from hb_core.domain_lease import DomainLease, DomainsExhausted, lease_domain
from rclpy.node import Node

from hb_experiments.graph_nodes import HARDWARE_PLANT_NODES, RIG_NODES
from hb_experiments.run_result import RunFailed

DOMAIN_VARIABLE = "ROS_DOMAIN_ID"
DOMAIN_RANGE = (0, 232)
"""The ids rmw_fastrtps accepts."""

DISCOVERY_WAIT = 3.5
"""s the runner listens for another graph on its domain before it starts a node. A participant already
there is heard at its next announcement, within 3 s (Fast DDS's default announcement period)."""

GRAPH_NODE_NAMES = frozenset({exe for _, exe in RIG_NODES + HARDWARE_PLANT_NODES}
                             | {"hb_runner", "bag_recorder", "bag_replay", "valve_excitation", "hb_console"})
"""Node names of any hbrig run's graph: one of them on the domain is another run's."""

GRAPH_TOPICS = (*topics.RIG_TOPICS, topics.CLOCK, topics.DIAGNOSTICS, topics.OUTPUTS_APPLIED)
"""Topics a run publishes or records: another publisher on one of them would feed its nodes or its bag."""

MAX_OCCUPIED_LEASES = 5
"""Leased domains found occupied (by a process that does not lease) before ``private_domain`` gives up."""


_lease: DomainLease | None = None
"""This process's leased domain (``private_domain``), held until the process ends."""
_checked: set[int] = set()
"""Domains this process has found free of another graph (each is listened to once per process)."""


def explicit_domain(env: Mapping[str, str]) -> int | None:
    """The domain ``env`` sets (``ROS_DOMAIN_ID``), or None when it sets none (unset or empty).

    Raises:
        ValueError: ``ROS_DOMAIN_ID`` is not an integer in 0..232.
    """
    text = env.get(DOMAIN_VARIABLE, "").strip()
    if not text:
        return None
    low, high = DOMAIN_RANGE
    if not (text.isdigit() and low <= int(text) <= high):
        raise ValueError(f"{DOMAIN_VARIABLE}={text!r}: allowed an integer in {low}..{high}, "
                         f"or unset (the run then leases a free domain of its own)")
    return int(text)


def other_graph(domain_id: int, wait: float = DISCOVERY_WAIT, beside: frozenset[str] = frozenset()) -> list[str]:
    """What of another graph is on ``domain_id``, seen within ``wait`` s: each node of a hbrig name
    (``"/sim_plant"``) and each node publishing on a rig topic (``"/sim_plant publishes /bearing/state, ..."``);
    [] if none. Nodes of ``beside`` (full names, e.g. the console that started the run) are not counted.

    Listens from a participant of its own, through a node of a name no run checks for. Once something is
    seen it listens up to ``NAMING_WAIT`` s more for the publishers' node names (they come after the endpoints).
    """
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain_id)
    try:
        node = Node(f"hb_domain_check_{os.getpid()}", context=context)
        executor = rclpy.executors.SingleThreadedExecutor(context=context)
        executor.add_node(node)
        resolved = [node.resolve_topic_name(t) for t in GRAPH_TOPICS]
        deadline = time.monotonic() + wait
        found: list[str] = []
        unnamed = False
        while time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
            names = [_full_name(name, ns) for name, ns in node.get_node_names_and_namespaces()
                     if name in GRAPH_NODE_NAMES and _full_name(name, ns) not in beside]
            publishing: dict[str, list[str]] = {}
            for t in resolved:
                for p in node.get_publishers_info_by_topic(t):
                    if (publisher := _full_name(p.node_name, p.node_namespace)) not in beside:
                        publishing.setdefault(publisher, []).append(t)
            found = names + [f"{n} publishes {', '.join(ts)}" for n, ts in publishing.items()]
            unnamed = any(UNKNOWN_NODE in n for n in publishing)
            if found and not unnamed:
                break
            if found:
                deadline = min(deadline, time.monotonic() + NAMING_WAIT)
        executor.shutdown()
        node.destroy_node()
        return [f.replace(f"{UNKNOWN_NAMESPACE}/{UNKNOWN_NODE}", "a node not yet named") for f in found]
    finally:
        rclpy.shutdown(context=context)


UNKNOWN_NODE, UNKNOWN_NAMESPACE = "_NODE_NAME_UNKNOWN_", "_NODE_NAMESPACE_UNKNOWN_"
"""What the graph says of a publisher whose node's name has not arrived yet (rmw's ros_discovery_info)."""

NAMING_WAIT = 1.0
"""s ``other_graph`` waits for the names of the nodes it saw publish."""


def _full_name(name: str, namespace: str) -> str:
    return f"{namespace.rstrip('/')}/{name}"


def repeated_names(names_and_namespaces: Iterable[tuple[str, str]], names: Iterable[str],
                   passed: Container[str] = ()) -> list[str]:
    """Those of ``names`` (full node names, ``"/sim_plant"``) that ``names_and_namespaces`` (a node's
    ``get_node_names_and_namespaces()``) lists more than once, in ``names``' order, leaving out ``passed``:
    a second node of one of a run's names is another graph's."""
    on_domain = Counter(_full_name(name, ns) for name, ns in names_and_namespaces)
    return [n for n in names if on_domain[n] > 1 and n not in passed]


def other_graph_message(domain_id: int, found: Sequence[str]) -> str:
    return (f"another ROS graph on domain {domain_id}: {', '.join(found)}; set {DOMAIN_VARIABLE} to another "
            f"domain, or unset it (the run then leases a free one)")


def private_domain(check: bool = True) -> int:
    """This process's own domain: leased once (``hb_core.domain_lease``) and held until the process ends.

    With ``check``, the domain is also listened to once (``other_graph``); one found occupied by a process
    that does not lease is kept leased, so no run takes it, and the next is tried.

    Returns:
        The domain id.

    Raises:
        RunFailed: no free domain (every id leased, or ``MAX_OCCUPIED_LEASES`` found occupied).
    """
    global _lease
    occupied: list[DomainLease] = []
    try:
        while True:
            if _lease is None:
                try:
                    _lease = lease_domain(skip={lease.domain_id for lease in occupied})
                except DomainsExhausted as err:
                    raise RunFailed(str(err)) from err
            domain_id = _lease.domain_id
            if not check or domain_id in _checked:
                return domain_id
            found = other_graph(domain_id)
            if not found:
                _checked.add(domain_id)
                return domain_id
            print(f"graph_run: leased domain {domain_id} is in use by a process that does not lease it "
                  f"({', '.join(found)}); trying another", file=sys.stderr, flush=True)
            occupied.append(_lease)
            _lease = None
            if len(occupied) >= MAX_OCCUPIED_LEASES:
                raise RunFailed(f"no free ROS domain: {len(occupied)} leased domains were in use by processes "
                                f"that do not lease them; set {DOMAIN_VARIABLE}")
    finally:
        for lease in occupied:
            lease.release()


def run_domain(env: Mapping[str, str] | None = None, beside: frozenset[str] = frozenset()) -> tuple[int, bool]:
    """The domain a run in ``env`` (default: this process's environment) uses, and whether it is leased:
    ``ROS_DOMAIN_ID`` when set, checked free of another graph but the nodes ``beside`` (once per process);
    else ``private_domain()``.

    Raises:
        ValueError: ``ROS_DOMAIN_ID`` is not a valid domain id.
        RunFailed: another graph is on the domain set, or no domain could be leased.
    """
    given = explicit_domain(os.environ if env is None else env)
    if given is None:
        return private_domain(), True
    if given not in _checked:
        found = other_graph(given, beside=beside)
        if found:
            raise RunFailed(other_graph_message(given, found))
        _checked.add(given)
    return given, False

"""One agent process: a vehicle's companion computer, as ``python -m gcs.agent``.

It joins the Zenoh network as a peer, subscribes to every agent's state and
to its own ticks, and for each tick (:class:`gcs.agent.node.AgentNode`)
publishes its state and its setpoint. Zenoh's threads only put payloads on a
queue; this process's main thread does all the work, in arrival order (the
state messages that came before a tick are taken in before it). A tick is
held until the state messages of the tick before, from every agent that
answered it, have arrived (at most half of ``reply_timeout_s``), so each
agent steps on the same data whatever order Zenoh delivers in.

Until its first tick it announces itself (a setpoint of step
:data:`~gcs.agent.messages.READY_STEP`) once it is connected to every other
process of the swarm. A tick flagged ``STOP`` ends it. When no tick has come
for ``algorithm.decentralised.gcs_timeout_s`` (the GCS is gone), it sends a
land request for its vehicle and ends; before its first tick, it ends when
the process that started it is gone.

Its Zenoh session takes ``algorithm.decentralised.zenoh`` (TLS,
user/password); on a companion computer ``--tls-cert``/``--tls-key``/``--user``
give this agent's own identity, the password comes from the mission file or
``$FLYSAFE_ZENOH_PASSWORD`` (never the command line). A session that cannot
open (a router that refuses it) ends the agent with :data:`EXIT_NO_NETWORK`.
"""

from __future__ import annotations

import argparse
import logging
import os
import queue
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from gcs.agent.keys import ALL_STATES, setpoint_key, state_key, tick_key
from gcs.agent.link import AgentLink, peer_settings
from gcs.agent.messages import READY_STEP, AgentCommand, MessageError, SetpointMessage, TickFlags, TickMessage, decode
from gcs.agent.node import AgentNode
from gcs.config.loader import MissionFileError, load_mission
from gcs.config.models import AgentZenohConfig, MissionConfig
from mocap.cli_options import PASSWORD_ENV
from mocap.errors import MocapError

log = logging.getLogger(__name__)

ANNOUNCE_PERIOD_S = 0.1
"""How often an agent waiting for its first tick says it is ready."""
STATE_POLL_S = 0.005
"""How often a held tick checks its deadline while no message comes."""
EXIT_GCS_LOST = 3
EXIT_AGENT_FAULT = 4
EXIT_NO_NETWORK = 5
"""The agent's Zenoh session could not be opened (bad settings, or the router refused it)."""


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="python -m gcs.agent", description="One vehicle's decentralised FFPSO agent.")
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("--config", help="the mission as JSON (MissionConfig), as the GCS writes it for the agents it starts")
    source.add_argument("--mission", help="the mission file (YAML), on a companion computer")
    parser.add_argument("--vehicle", required=True, help="the vehicle id this agent steers")
    parser.add_argument("--listen", default=None, help="Zenoh endpoint to listen on, e.g. tcp/127.0.0.1:7461")
    parser.add_argument("--connect", action="append", default=[], help="Zenoh endpoint to connect to (repeatable)")
    parser.add_argument(
        "--router", default=None, help="a Zenoh router endpoint (several hosts): the agent is its client, --listen and --connect unused"
    )
    parser.add_argument("--peers", type=int, default=0, help="how many peers to be connected to before announcing itself")
    identity = parser.add_argument_group(
        "identity",
        "This agent's own identity on the agents' network, in place of algorithm.decentralised.zenoh's "
        f"(the password: the mission file's, or ${PASSWORD_ENV}; never on the command line).",
    )
    identity.add_argument("--tls-root-ca", metavar="PEM", help="the lab CA (TLS)")
    identity.add_argument("--tls-cert", metavar="PEM", help="this agent's certificate (TLS)")
    identity.add_argument("--tls-key", metavar="PEM", help="its private key (TLS)")
    identity.add_argument("--user", help="the Zenoh user name this agent presents")
    return parser.parse_args(argv)


def agent_auth(config: MissionConfig, args: argparse.Namespace) -> AgentZenohConfig:
    """The mission's ``algorithm.decentralised.zenoh`` with this agent's identity options in place of its keys."""
    auth = config.algorithm.decentralised.zenoh
    overrides = {name: getattr(args, name) for name in ("tls_root_ca", "tls_cert", "tls_key", "user") if getattr(args, name) is not None}
    if "user" in overrides and overrides["user"] != auth.user:
        overrides["password"] = None  # the mission's password is another user's: take $FLYSAFE_ZENOH_PASSWORD
    return auth.model_copy(update=overrides)


def run_agent(config: MissionConfig, vehicle_id: str, link_args: argparse.Namespace) -> int:
    """Serve ticks until told to stop (exit 0), the GCS is gone (:data:`EXIT_GCS_LOST`) or the agent fails
    (:data:`EXIT_AGENT_FAULT`, after a land request)."""
    node = AgentNode(config, vehicle_id)
    settings = config.algorithm.decentralised
    inbox: queue.SimpleQueue[tuple[str, bytes]] = queue.SimpleQueue()
    mine = tick_key(vehicle_id)
    link = AgentLink(
        peer_settings(link_args.listen, link_args.connect, link_args.router, agent_auth(config, link_args)),
        publish_keys=(state_key(vehicle_id), setpoint_key(vehicle_id)),
        subscribe_keys=(ALL_STATES, mine),
        on_payload=lambda key, payload: inbox.put((key, payload)),
    )
    ready = SetpointMessage(node.index, READY_STEP, AgentCommand.FLY, np.zeros(3)).encode()
    started = False
    parent = os.getppid()
    last_tick = time.monotonic()
    next_announce = 0.0
    waiting: TickMessage | None = None  # a tick held until the states it says are on their way have come
    wait_until = 0.0
    try:
        while True:
            now = time.monotonic()
            if not started and now >= next_announce and link.peers() >= link_args.peers:
                link.put(setpoint_key(vehicle_id), ready)
                next_announce = now + ANNOUNCE_PERIOD_S
            if not started and os.getppid() != parent:  # the GCS that started us is gone before the search began
                return EXIT_GCS_LOST
            if started and waiting is None and now - last_tick > settings.gcs_timeout_s:
                log.warning("%s: no tick for %.1f s: the GCS is gone, requesting a landing", vehicle_id, settings.gcs_timeout_s)
                land = SetpointMessage(node.index, 0, AgentCommand.LAND, np.zeros(3)).encode()
                link.put(setpoint_key(vehicle_id), land)
                return EXIT_GCS_LOST
            if waiting is not None and (now >= wait_until or node.has_states_of(waiting.previous_step, waiting.answered_indices())):
                if now >= wait_until:
                    log.debug("%s: step %d without every neighbour's state of step %d", vehicle_id, waiting.step, waiting.previous_step)
                _step(node, link, vehicle_id, waiting)
                waiting, last_tick = None, time.monotonic()
                continue
            try:
                key, payload = inbox.get(timeout=STATE_POLL_S if waiting is not None else ANNOUNCE_PERIOD_S)
            except queue.Empty:
                continue
            if key != mine:
                node.receive(payload, key)
                continue
            tick = _tick_of(node, payload)
            if tick is None:
                continue
            if tick.flags & TickFlags.STOP:
                return 0
            if waiting is not None:  # a newer tick came before the states of the held one: step the held one now
                _step(node, link, vehicle_id, waiting)
            started, waiting, wait_until = True, tick, time.monotonic() + settings.reply_timeout_s / 2.0
    except Exception:
        log.exception("%s: the agent failed: requesting a landing", vehicle_id)
        link.put(setpoint_key(vehicle_id), SetpointMessage(node.index, 0, AgentCommand.LAND, np.zeros(3)).encode())
        return EXIT_AGENT_FAULT
    finally:
        link.close()


def _tick_of(node: AgentNode, payload: bytes) -> TickMessage | None:
    """The tick in ``payload``, or None (counted as malformed)."""
    try:
        tick = decode(payload)
    except MessageError as error:
        node.counters.malformed += 1
        log.debug("%s: malformed tick dropped: %s", node.vehicle_id, error)
        return None
    if not isinstance(tick, TickMessage):
        node.counters.malformed += 1
        return None
    return tick


def _step(node: AgentNode, link: AgentLink, vehicle_id: str, tick: TickMessage) -> None:
    """One tick: the agent's state to every agent, its setpoint to the GCS."""
    state, setpoint = node.tick(tick.step, tick.time_s, tick.goal_epoch, tick.position_m, tick.velocity_mps, tick.fitness)
    link.put(state_key(vehicle_id), state.encode())
    link.put(setpoint_key(vehicle_id), setpoint.encode())


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format=f"agent {args.vehicle}: %(levelname)s %(message)s")
    try:
        if args.mission is not None:
            config = load_mission(args.mission)
        else:
            config = MissionConfig.model_validate_json(Path(args.config).read_text(encoding="utf-8"))
    except MissionFileError as error:
        print(f"error: {error.report()}", file=sys.stderr)
        return 2
    except (OSError, ValueError) as error:
        print(f"error: --config {args.config}: {error}", file=sys.stderr)
        return 2
    if args.vehicle not in [vehicle.id for vehicle in config.vehicles]:
        print(
            f"error: --vehicle {args.vehicle!r} is not in the mission ({', '.join(vehicle.id for vehicle in config.vehicles)})",
            file=sys.stderr,
        )
        return 2
    try:
        return run_agent(config, args.vehicle, args)
    except MocapError as error:  # the settings, or the network refused this agent (a router checks who connects)
        print(f"error: agent {args.vehicle}: Zenoh: {error}", file=sys.stderr)
        return EXIT_NO_NETWORK
    except KeyboardInterrupt:
        return 130

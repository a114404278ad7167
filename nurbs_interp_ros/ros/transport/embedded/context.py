"""The DDS side of a context: one Cyclone participant, ros_discovery_info and the graph."""
from __future__ import annotations

import threading
from typing import Any, Sequence

from .. import msgs
from ..discovery import DiscoverySettings, settings_from_env
from ..names import dds_type_name, ros_topic_name, ros_type_from_dds
from ..params import RosArgs, parse_ros_args
from . import signals
from .exceptions import RCLError
from .qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy, to_dds_qos

DISCOVERY_TOPIC = "ros_discovery_info"
_DISCOVERY_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                            durability=DurabilityPolicy.TRANSIENT_LOCAL)
_ANY_STATE = 0x7F  # SampleState.Any | ViewState.Any | InstanceState.Any
_Gid = msgs.REGISTRY["rmw_dds_common/msg/Gid"]
_NodeInfo = msgs.REGISTRY["rmw_dds_common/msg/NodeEntitiesInfo"]
_PartInfo = msgs.REGISTRY["rmw_dds_common/msg/ParticipantEntitiesInfo"]


def user_data_typehash(ros_type: str) -> bytes:
    """Endpoint USER_DATA as rmw_cyclonedds writes it."""
    return f"typehash={msgs.TYPE_HASHES[ros_type]};".encode()


def delete_entity(entity: Any) -> None:
    """Delete a Cyclone entity now (Python only deletes on garbage collection)."""
    if entity is None:
        return
    ref = getattr(entity, "_ref", None)
    if ref is not None and ref in entity._entities:
        del entity._entities[ref]
        entity._delete(ref)


# A Domain made with an explicit config belongs to every context of this process on that domain
# id: deleting it deletes all their participants, so it goes with the last of them.
_DOMAINS: dict[int, list] = {}        # domain id -> [Domain or None (not ours), contexts on it]
_DOMAINS_LOCK = threading.Lock()


def _hold_domain(domain_id: int, config: str) -> None:
    from cyclonedds.core import DDSException
    from cyclonedds.domain import Domain
    with _DOMAINS_LOCK:
        held = _DOMAINS.get(domain_id)
        if held is None:
            try:
                held = [Domain(domain_id, config=config), 0]
            except DDSException:       # made outside this module (a participant without config)
                held = [None, 0]
            _DOMAINS[domain_id] = held
        held[1] += 1


def _release_domain(domain_id: int) -> None:
    with _DOMAINS_LOCK:
        held = _DOMAINS[domain_id]
        held[1] -= 1
        if held[1] == 0:
            del _DOMAINS[domain_id]
            delete_entity(held[0])


def write_raw(writer: Any, data: bytes) -> None:
    """Write serialized XCDR1 bytes (padded to 4 like Cyclone's own writer) as one sample."""
    from cyclonedds._clayer import ddspy_write
    pad = -len(data) % 4
    ret = ddspy_write(writer._ref, data + bytes(pad) if pad else data)
    if ret < 0:
        from cyclonedds.core import DDSException
        raise DDSException(ret, "write failed")


def take_raw(reader: Any, n: int) -> list:
    """Take up to n samples as (bytes, SampleInfo) without deserializing."""
    from cyclonedds._clayer import ddspy_take
    ret = ddspy_take(reader._ref, _ANY_STATE, n)
    if isinstance(ret, int):
        from cyclonedds.core import DDSException
        raise DDSException(ret, "take failed")
    return ret


def gid_bytes(entity: Any) -> bytes:
    """rmw_cyclonedds' GID of an entity: the 16 GUID bytes (prefix + entity id)."""
    return entity.guid.bytes


class Context:
    """rclpy.Context look-alike; the participant is created with the first node."""

    def __init__(self) -> None:
        self._lock = threading.RLock()
        self._ok = False
        self.args = RosArgs()
        self.settings: DiscoverySettings | None = None
        self._held_domain = self._dp = None
        self._disc_writer = self._disc_reader = None
        self._pub_reader = self._part_reader = None
        self.waitset = self.guard = None
        self._nodes: list[Any] = []
        self._remote: dict[bytes, list[tuple[str, str, list[bytes], list[bytes]]]] = {}
        self._on_shutdown: list[Any] = []
        self._topics: dict = {}

    # ------------------------------------------------------------------ lifecycle
    def init(self, args: Sequence[str] | None = None, domain_id: int | None = None) -> None:
        with self._lock:
            if self._ok:
                raise RuntimeError("Context.init() must only be called once")
            import sys
            self.args = parse_ros_args(sys.argv if args is None else args)
            self.settings = settings_from_env()
            if domain_id is not None:
                self.settings = DiscoverySettings(domain_id, *list(vars(self.settings).values())[1:])
            self._ok = True
        signals.register_context(self)

    def ok(self) -> bool:
        return self._ok

    def on_shutdown(self, callback) -> None:
        self._on_shutdown.append(callback)

    def shutdown(self) -> None:
        """Invalidate the context, call the on_shutdown callbacks, wake the executors."""
        with self._lock:
            if not self._ok:
                raise RCLError("failed to shutdown: rcl_shutdown already called on the given "
                               "context")
            self._ok = False
            callbacks, self._on_shutdown = self._on_shutdown, []
        signals.unregister_context(self)
        for cb in callbacks:
            cb()
        self._wake()

    def _shutdown_by_signal(self) -> None:
        """What rclpy's signal handler does (rcl_shutdown): invalidate and wake, no callbacks."""
        with self._lock:
            self._ok = False
        self._wake()

    def _wake(self) -> None:
        guard = self.guard
        if guard is not None:
            guard.set(True)

    def try_shutdown(self) -> None:
        if self._ok:
            self.shutdown()

    def destroy(self) -> None:
        """Delete the participant (after the nodes are gone)."""
        with self._lock:
            if self._disc_writer is not None and self._ok is False:
                from cyclonedds.core import DDSException
                try:                 # tell peers our nodes are gone (rmw relies on dispose)
                    write_raw(self._disc_writer, msgs.serialize(_PartInfo(gid=_Gid(data=self.gid))))
                except DDSException:  # best effort on the way out: peers also see us leave
                    pass
            delete_entity(self._dp)
            if self._held_domain is not None:
                _release_domain(self._held_domain)
            self._dp = self._held_domain = self._disc_writer = self._disc_reader = None
            self._pub_reader = self._part_reader = None
            self._topics.clear()
            self.waitset = self.guard = None

    # ------------------------------------------------------------------ participant
    @property
    def participant(self):
        with self._lock:
            if self._dp is None:
                self._create_participant()
            return self._dp

    def _create_participant(self) -> None:
        from cyclonedds.builtin import (BuiltinDataReader, BuiltinTopicDcpsParticipant,
                                        BuiltinTopicDcpsPublication)
        from cyclonedds.core import GuardCondition, Policy, Qos, WaitSet
        from cyclonedds.domain import DomainParticipant
        from cyclonedds.pub import DataWriter
        from cyclonedds.sub import DataReader
        from cyclonedds.topic import Topic
        if not self._ok:
            raise RuntimeError("rclpy.init() has not been called")
        s = self.settings
        if s.config is not None:          # None: Cyclone reads CYCLONEDDS_URI / its defaults
            _hold_domain(s.domain_id, s.config)
            self._held_domain = s.domain_id    # this context holds that Domain
        self._dp = DomainParticipant(s.domain_id, qos=Qos(Policy.Userdata(data=b"enclave=/;")))
        self.gid = gid_bytes(self._dp)
        topic = Topic(self._dp, DISCOVERY_TOPIC, _PartInfo)
        self._disc_writer = DataWriter(self._dp, topic, to_dds_qos(
            _DISCOVERY_QOS, user_data_typehash("rmw_dds_common/msg/ParticipantEntitiesInfo")))
        rqos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=256,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self._disc_reader = DataReader(self._dp, topic, Qos(
            *to_dds_qos(rqos, user_data_typehash("rmw_dds_common/msg/ParticipantEntitiesInfo")),
            Policy.IgnoreLocal.Participant))
        self._pub_reader = BuiltinDataReader(self._dp, BuiltinTopicDcpsPublication)
        self._part_reader = BuiltinDataReader(self._dp, BuiltinTopicDcpsParticipant)
        self.waitset = WaitSet(self._dp)
        self.guard = GuardCondition(self._dp)
        self.waitset.attach(self.guard)

    # ------------------------------------------------------------------ graph
    def add_node(self, node: Any) -> None:
        with self._lock:
            self._nodes.append(node)
        self.publish_graph()

    def remove_node(self, node: Any) -> None:
        with self._lock:
            if node in self._nodes:
                self._nodes.remove(node)
            last = not self._nodes
        self.publish_graph()
        if last and not self._ok:
            self.destroy()

    def topic(self, dds_name: str, msg_type: type):
        """The participant's Cyclone Topic for a DDS name (created once)."""
        from cyclonedds.topic import Topic
        with self._lock:
            key = (dds_name, msg_type)
            if key not in self._topics:
                self._topics[key] = Topic(self.participant, dds_name, msg_type)
            return self._topics[key]

    def publish_graph(self) -> None:
        """Write ParticipantEntitiesInfo with every local node and its endpoint GIDs."""
        with self._lock:
            if self._disc_writer is None:
                return
            infos = [_NodeInfo(node_namespace=n.get_namespace(), node_name=n.get_name(),
                               reader_gid_seq=[_Gid(data=g) for g in n._reader_gids()],
                               writer_gid_seq=[_Gid(data=g) for g in n._writer_gids()])
                     for n in self._nodes]
            write_raw(self._disc_writer, msgs.serialize(
                _PartInfo(gid=_Gid(data=self.gid), node_entities_info_seq=infos)))

    def _alive_participants(self) -> set[bytes]:
        from cyclonedds.core import InstanceState, ReadCondition, SampleState, ViewState
        rc = ReadCondition(self._part_reader, SampleState.Any | ViewState.Any | InstanceState.Alive)
        try:
            return {s.key.bytes for s in self._part_reader.read(N=4096, condition=rc)}
        finally:
            delete_entity(rc)

    def _update_remote(self) -> None:
        with self._lock:
            if self._disc_reader is None:
                return
            for data, info in take_raw(self._disc_reader, 4096):
                if not info.valid_data:
                    continue
                sample = msgs.deserialize(data, _PartInfo)
                self._remote[bytes(sample.gid.data)] = [
                    (ni.node_namespace, ni.node_name,
                     [bytes(g.data) for g in ni.reader_gid_seq],
                     [bytes(g.data) for g in ni.writer_gid_seq])
                    for ni in sample.node_entities_info_seq]
            alive = self._alive_participants()
            for gid in [g for g in self._remote if g not in alive]:
                del self._remote[gid]

    def node_names_and_namespaces(self) -> list[tuple[str, str]]:
        """(name, namespace) of local and discovered remote nodes."""
        self.participant
        self._update_remote()
        with self._lock:
            out = [(n.get_name(), n.get_namespace()) for n in self._nodes]
            for nodes in self._remote.values():
                out.extend((name, ns) for ns, name, _, _ in nodes)
        return out

    def _node_of_writer(self, gid: bytes) -> tuple[str, str]:
        for n in self._nodes:
            if gid in n._writer_gids():
                return n.get_name(), n.get_namespace()
        for nodes in self._remote.values():
            for ns, name, _, writers in nodes:
                if gid in writers:
                    return name, ns
        return "", ""

    def publications(self) -> list[dict[str, Any]]:
        """Alive DDS writers on ROS topics: topic, type, qos, gid, node name/namespace."""
        from cyclonedds.core import InstanceState, ReadCondition, SampleState, ViewState
        self.participant
        self._update_remote()
        rc = ReadCondition(self._pub_reader, SampleState.Any | ViewState.Any | InstanceState.Alive)
        try:
            samples = self._pub_reader.read(N=4096, condition=rc)
        finally:
            delete_entity(rc)
        out = []
        with self._lock:
            for s in samples:
                topic, rtype = ros_topic_name(s.topic_name), ros_type_from_dds(s.type_name)
                if topic is None or rtype is None:
                    continue
                gid = s.key.bytes
                name, ns = self._node_of_writer(gid)
                out.append({"topic": topic, "type": rtype, "qos": _profile_from_dds(s.qos),
                            "gid": gid, "node_name": name, "node_namespace": ns})
        return out


def _profile_from_dds(qos: Any) -> QoSProfile:
    from cyclonedds.core import Policy
    rel, dur, hist, depth = ReliabilityPolicy.RELIABLE, DurabilityPolicy.VOLATILE, \
        HistoryPolicy.KEEP_LAST, 1
    for p in qos:
        if p is Policy.Reliability.BestEffort:
            rel = ReliabilityPolicy.BEST_EFFORT
        elif p is Policy.Durability.TransientLocal:
            dur = DurabilityPolicy.TRANSIENT_LOCAL
        elif p is Policy.History.KeepAll:
            hist = HistoryPolicy.KEEP_ALL
        elif isinstance(p, Policy.History.KeepLast):
            depth = p.depth
    return QoSProfile(history=hist, depth=depth, reliability=rel, durability=dur)


__all__ = ["Context", "dds_type_name", "user_data_typehash", "gid_bytes", "delete_entity"]

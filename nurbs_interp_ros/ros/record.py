"""rosbag2 recorder (MCAP, metadata version 9) over the rclpy-shaped API, and a bag reader.

Samples are recorded as the CDR bytes received from DDS (raw subscriptions), stamped with
the receive time, under their Jazzy type names, with the publishers' offered QoS; the same
code runs on real rclpy and on the embedded transport.

CLI: ``nurbs_record -o BAG [TOPIC[:pkg/msg/Type] ...] [--duration S]
[--until-topic T --until-json-field FIELD[=VALUE]]``. No topics: record every topic seen.
Stops on SIGINT/SIGTERM, after ``--duration``, or when a ``std_msgs/String`` on ``T``
carries JSON whose FIELD (dotted path) is truthy / equals VALUE; what the readers received
before the stop is recorded, and the bag is always closed.
"""
from __future__ import annotations

import argparse
import json
import re
import signal
import sys
import threading
import time
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

_INFINITE = (9223372036, 854775807)          # how rosbag2 writes RMW_DURATION_INFINITE
ROS_DISTRO = "jazzy"                          # the bags' types are rosbags' Jazzy typestore
_TYPESTORE = None


def _typestore():
    global _TYPESTORE
    if _TYPESTORE is None:
        from rosbags.typesys import Stores, get_typestore
        _TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
    return _TYPESTORE


def _bag_qos(profile: Any):
    """rosbags Qos from an rclpy(-like) QoSProfile (enum values are rmw's in both)."""
    from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness,
                                    QosReliability, QosTime)
    inf = QosTime(*_INFINITE)
    return Qos(history=QosHistory(int(profile.history)), depth=int(profile.depth),
               reliability=QosReliability(int(profile.reliability)),
               durability=QosDurability(int(profile.durability)), deadline=inf, lifespan=inf,
               liveliness=QosLiveliness.AUTOMATIC, liveliness_lease_duration=inf,
               avoid_ros_namespace_conventions=False)


def _with_ros_distro(metadata: str) -> str:
    """``ros_distro: jazzy`` for the ``ros_distro: rosbags`` rosbags writes (it has no option)."""
    return re.sub(r"(?m)^(\s*ros_distro:\s*)rosbags\s*$", rf"\g<1>{ROS_DISTRO}", metadata)


def _close_writer(writer: Any) -> None:
    """Close a rosbags Writer; metadata.yaml and the MCAP file's own copy say ROS_DISTRO."""
    storage_close = writer.storage.close
    writer.storage.close = lambda version, metadata: storage_close(version,
                                                                   _with_ros_distro(metadata))
    writer.close()
    writer.metapath.write_text(_with_ros_distro(writer.metapath.read_text()))


class Recorder:
    """Record topics of a running node into a rosbag2 MCAP bag.

    ``topics_with_types``: ``{topic: 'pkg/msg/Type'}`` or pairs. Callbacks run in the
    node's spin thread, so the caller keeps spinning the node between ``start`` and ``stop``.
    """

    def __init__(self, node: Any, topics_with_types: Mapping[str, str] | Iterable[tuple[str, str]],
                 path: str | Path, *, ros: Any = None, depth: int = 1000):
        from .transport import rclpy_api
        self.node, self.path, self.depth = node, Path(path), depth
        self.ros = ros or rclpy_api()
        items = topics_with_types.items() if isinstance(topics_with_types, Mapping) \
            else topics_with_types
        self._pending = [(node.resolve_topic_name(t) if hasattr(node, "resolve_topic_name")
                          else t, ty) for t, ty in items]
        self._lock = threading.Lock()
        self._writer = None
        self._subs: dict[str, Any] = {}
        self.counts: dict[str, int] = {}

    @property
    def topics(self) -> list[str]:
        return list(self._subs)

    def start(self) -> "Recorder":
        from rosbags.rosbag2 import StoragePlugin, Writer
        self._writer = Writer(self.path, version=9, storage_plugin=StoragePlugin.MCAP)
        self._writer.open()
        pending, self._pending = self._pending, []
        for topic, type_name in pending:
            self.add_topic(topic, type_name)
        return self

    def add_topic(self, topic: str, type_name: str) -> None:
        """Start recording one more topic (also while recording)."""
        qos_mod = self.ros.rclpy.qos
        with self._lock:
            if self._writer is None:
                self._pending.append((topic, type_name))
                return
            if topic in self._subs:
                return
        infos = [i for i in self.node.get_publishers_info_by_topic(topic)
                 if i.topic_type == type_name]
        offered = [i.qos_profile for i in infos] or [qos_mod.QoSProfile(depth=10)]
        reliability = qos_mod.ReliabilityPolicy.RELIABLE
        if infos and all(int(p.reliability) == int(qos_mod.ReliabilityPolicy.BEST_EFFORT)
                         for p in offered):
            reliability = qos_mod.ReliabilityPolicy.BEST_EFFORT
        durability = qos_mod.DurabilityPolicy.VOLATILE
        if infos and all(int(p.durability) == int(qos_mod.DurabilityPolicy.TRANSIENT_LOCAL)
                         for p in offered):
            durability = qos_mod.DurabilityPolicy.TRANSIENT_LOCAL
        conn = self._writer.add_connection(
            topic, type_name, typestore=_typestore(), serialization_format="cdr",
            offered_qos_profiles=[_bag_qos(p) for p in offered])
        qos = qos_mod.QoSProfile(depth=self.depth, reliability=reliability,
                                 durability=durability)
        sub = self.node.create_subscription(
            self.ros.get_message(type_name), topic,
            lambda data, c=conn, t=topic: self._on_sample(c, t, data), qos, raw=True)
        with self._lock:
            self._subs[topic] = sub
            self.counts.setdefault(topic, 0)

    def _on_sample(self, conn: Any, topic: str, data: bytes) -> None:
        stamp = self.node.get_clock().now().nanoseconds
        with self._lock:
            if self._writer is None:
                return
            self._writer.write(conn, stamp, bytes(data))
            self.counts[topic] += 1

    def publisher_counts(self) -> dict[str, int]:
        """Writers each recording reader has matched."""
        with self._lock:
            subs = dict(self._subs)
        return {topic: sub.get_publisher_count() for topic, sub in subs.items()}

    def drain(self, spin_once: Any) -> None:
        """Record what the readers already hold: call ``spin_once`` (one non-blocking spin of
        the node) until more spins than there are subscriptions in a row record nothing, or
        until as many samples as the readers can hold were recorded (live topics go on)."""
        idle, recorded = 0, sum(self.counts.values())
        limit = recorded + self.depth * len(self._subs)
        while idle <= len(self._subs) and recorded < limit:
            spin_once()
            now = sum(self.counts.values())
            idle = 0 if now > recorded else idle + 1
            recorded = now

    def stop(self) -> dict[str, int]:
        """Stop the subscriptions and close the bag (writes metadata.yaml); returns counts."""
        with self._lock:
            subs, self._subs = dict(self._subs), {}
            writer, self._writer = self._writer, None
        for sub in subs.values():
            try:
                self.node.destroy_subscription(sub)
            except RuntimeError:   # rclpy: the node's handle is already gone at shutdown
                pass
        if writer is not None:
            _close_writer(writer)
        return dict(self.counts)

    def __enter__(self) -> "Recorder":
        return self.start()

    def __exit__(self, *exc: Any) -> None:
        self.stop()


def read_bag(path: str | Path, *, raw: bool = False) -> dict[str, list[tuple[int, Any]]]:
    """``{topic: [(stamp_ns, msg), ...]}`` in bag order, decoded with rosbags' Jazzy types
    (``raw=True``: the CDR bytes)."""
    from rosbags.rosbag2 import Reader
    out: dict[str, list[tuple[int, Any]]] = {}
    with Reader(path) as reader:
        for conn in reader.connections:
            out.setdefault(conn.topic, [])
        for conn, stamp, data in reader.messages():
            msg = bytes(data) if raw else _typestore().deserialize_cdr(data, conn.msgtype)
            out[conn.topic].append((stamp, msg))
    return out


def _json_field_matches(text: str, spec: str) -> bool:
    """``field.path`` is truthy, or ``field.path=value`` equals (JSON or string compare)."""
    path, _, want = spec.partition("=")
    try:
        value: Any = json.loads(text)
        for key in path.split("."):
            value = value[int(key)] if isinstance(value, list) else value[key]
    except (ValueError, KeyError, IndexError, TypeError):
        return False
    if not _:
        return bool(value)
    try:
        return value == json.loads(want)
    except ValueError:
        return str(value) == want


def _parse_args(argv: Sequence[str]) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="nurbs_record", description=__doc__.split("\n\n")[0])
    p.add_argument("topics", nargs="*", help="TOPIC or TOPIC:pkg/msg/Type (none: all topics)")
    p.add_argument("-o", "--output", help="bag directory (must not exist); default "
                   "rosbag2_YYYY_MM_DD-HH_MM_SS")
    p.add_argument("--duration", type=float, help="stop after S seconds of recording")
    p.add_argument("--until-topic", help="std_msgs/String topic carrying JSON status")
    p.add_argument("--until-json-field", help="FIELD[.SUB][=VALUE] that ends the recording")
    p.add_argument("--discovery-timeout", type=float, default=10.0,
                   help="seconds to wait for the types of untyped topics (default 10)")
    args = p.parse_args(argv)
    if bool(args.until_topic) != bool(args.until_json_field):
        p.error("--until-topic and --until-json-field go together")
    return args


def record_main(argv: Sequence[str] | None = None) -> int:
    """Console entry point ``nurbs_record``."""
    from .shutdown import StopFlag
    from .transport import rclpy_api
    from .transport.params import remove_ros_args
    full = list(sys.argv if argv is None else ["nurbs_record", *argv])
    args = _parse_args(remove_ros_args(full)[1:])
    ros = rclpy_api()
    rclpy = ros.rclpy
    stop = StopFlag()
    # Our own SIGINT/SIGTERM handlers, not rclpy's: those would shut the context down at once
    # and drop what the readers hold; ours end the loop, then the readers are drained (a flag:
    # a handler must take no lock, ros.shutdown.StopFlag).
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.set())
    rclpy.init(args=full, signal_handler_options=ros.SignalHandlerOptions.NO)
    node = rclpy.node.Node("nurbs_record")
    log = node.get_logger()
    out = args.output or time.strftime("rosbag2_%Y_%m_%d-%H_%M_%S")
    recorder = Recorder(node, [], out, ros=ros)
    status = 0
    try:
        wanted = {}
        for spec in args.topics:
            topic, _, type_name = spec.partition(":")
            wanted[node.resolve_topic_name(topic)] = type_name or None
        record_all = not wanted
        recorder.start()
        if args.until_topic:
            until = node.resolve_topic_name(args.until_topic)

            def on_status(msg: Any) -> None:
                if _json_field_matches(msg.data, args.until_json_field):
                    log.info(f"stop condition met on {until}")
                    stop.set()
            node.create_subscription(ros.std_msgs.msg.String, until, on_status, 100)
        deadline_types = time.monotonic() + args.discovery_timeout
        started = time.monotonic()
        next_scan = 0.0
        publishers: dict[str, int] = {}
        while not stop.is_set():
            now = time.monotonic()
            if now >= next_scan and (record_all or any(v is None for v in wanted.values())
                                     or set(wanted) - set(recorder.topics)):
                seen = dict(node.get_topic_names_and_types())
                for topic in list(seen) if record_all else list(wanted):
                    type_name = wanted.get(topic) or (seen.get(topic) or [None])[0]
                    if type_name is None or topic in recorder.topics:
                        continue
                    try:
                        ros.get_message(type_name)
                    except (KeyError, ImportError, AttributeError):
                        if not record_all:
                            raise
                        continue
                    wanted[topic] = type_name
                    recorder.add_topic(topic, type_name)
                    log.info(f"recording {topic} [{type_name}]")
                missing = [t for t, v in wanted.items() if v is None]
                if missing and now > deadline_types:
                    log.error(f"no publisher found for {missing}: cannot tell their types "
                              "(give them as TOPIC:pkg/msg/Type)")
                    status = 2
                    break
                next_scan = now + 0.5
            for topic, n in recorder.publisher_counts().items():
                if n != publishers.get(topic):       # a reader matched (or lost) a writer
                    log.info(f"{topic}: {n} publisher(s)")
                    publishers[topic] = n
            if args.duration is not None and now - started >= args.duration:
                break
            rclpy.spin_once(node, timeout_sec=0.05)
        recorder.drain(lambda: rclpy.spin_once(node, timeout_sec=0.0))
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    finally:
        counts = recorder.stop()
        node.destroy_node()
        rclpy.try_shutdown()
    for topic, n in sorted(counts.items()):
        sys.stderr.write(f"{topic}: {n} messages\n")
    sys.stderr.write(f"bag: {out}\n")
    return status


if __name__ == "__main__":
    sys.exit(record_main())

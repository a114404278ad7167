"""Wire format of the embedded transport against rosbags' independent Jazzy typestore."""
import array

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore, get_types_from_msg

from nurbs_interp_ros.ros.transport import msgs
from nurbs_interp_ros.ros.transport.embedded.context import write_raw  # noqa: F401 (import check)
from nurbs_interp_ros.ros.transport.names import (dds_topic_name, dds_type_name,
                                                  ros_topic_name, ros_type_from_dds)

TS = get_typestore(Stores.ROS2_JAZZY)
M = msgs.REGISTRY

# rcl_interfaces' parameter services as in its Jazzy .srv files (request --- response); rosbags'
# typestore has the messages, not the services: register their two halves as messages.
SRV_FILES = {
    "GetParameters": ("string[] names", "ParameterValue[] values"),
    "SetParameters": ("Parameter[] parameters", "SetParametersResult[] results"),
    "SetParametersAtomically": ("Parameter[] parameters", "SetParametersResult result"),
    "ListParameters": ("uint64 DEPTH_RECURSIVE=0\nstring[] prefixes\nuint64 depth",
                       "ListParametersResult result"),
    "DescribeParameters": ("string[] names", "ParameterDescriptor[] descriptors"),
    "GetParameterTypes": ("string[] names", "uint8[] types"),
}


def _register_services(ts):
    nested = ("ParameterValue", "Parameter", "SetParametersResult", "ListParametersResult",
              "ParameterDescriptor")
    for name, halves in SRV_FILES.items():
        for half, text in zip(("Request", "Response"), halves):
            for n in nested:                 # a .srv names its package's messages bare
                text = text.replace(f"{n}[]", f"rcl_interfaces/{n}[]") \
                    .replace(f"{n} result", f"rcl_interfaces/{n} result")
            types = get_types_from_msg(text, f"rcl_interfaces/srv/{name}_{half}")
            # (rosbags files a 'pkg/srv/Name' under 'pkg/srv/msg/Name')
            ts.register({k.replace("/srv/msg/", "/srv/"): v for k, v in types.items()})


_register_services(TS)


def _header(sec=1_700_000_000, nsec=123_456_789, frame="base_link"):
    h = M["std_msgs/msg/Header"]()
    h.stamp.sec, h.stamp.nanosec, h.frame_id = sec, nsec, frame
    return h


def _samples():
    """(type name, populated instance) for every message type the transport carries."""
    js = M["sensor_msgs/msg/JointState"]()
    js.header = _header()
    js.name = [f"panda_joint{i}" for i in range(1, 7)]
    js.position = np.linspace(-1.5, 1.5, 6)                   # numpy input, like rclpy allows
    js.velocity = array.array("d", [0.25] * 6)
    js.effort = []                                            # empty sequence after full ones
    dim = [M["std_msgs/msg/MultiArrayDimension"](label="rows", size=2, stride=6),
           M["std_msgs/msg/MultiArrayDimension"](label="cols", size=3, stride=3)]
    fma = M["std_msgs/msg/Float64MultiArray"](
        layout=M["std_msgs/msg/MultiArrayLayout"](dim=dim, data_offset=1),
        data=[0.5, -2.0, 3.25, 1e-9, 7.0, -0.0])
    pose = M["geometry_msgs/msg/Pose"](
        position=M["geometry_msgs/msg/Point"](x=0.4, y=-0.1, z=0.3),
        orientation=M["geometry_msgs/msg/Quaternion"](x=0.0, y=1.0, z=0.0, w=0.0))
    D = msgs.diagnostic_msgs.msg
    status = [D.DiagnosticStatus(level=D.DiagnosticStatus.WARN, name="interp: feedrate",
                                 message="limited", hardware_id="panda",
                                 values=[D.KeyValue(key="v", value="0.1"),
                                         D.KeyValue(key="ä", value="ünïcode")]),
              D.DiagnosticStatus(level=2, name="odd", message="", hardware_id="", values=[])]
    Gid = M["rmw_dds_common/msg/Gid"]
    pei = M["rmw_dds_common/msg/ParticipantEntitiesInfo"](
        gid=Gid(data=bytes(range(16))),
        node_entities_info_seq=[M["rmw_dds_common/msg/NodeEntitiesInfo"](
            node_namespace="/", node_name="talker",
            reader_gid_seq=[Gid(data=bytes([1] * 16))],
            writer_gid_seq=[Gid(data=bytes([2] * 16)), Gid(data=bytes([3] * 16))])])
    return [
        ("builtin_interfaces/msg/Time", M["builtin_interfaces/msg/Time"](sec=-5, nanosec=999)),
        ("std_msgs/msg/Header", _header(frame="odd length")),
        ("std_msgs/msg/String", M["std_msgs/msg/String"](data="hello wörld")),
        ("std_msgs/msg/Float64", M["std_msgs/msg/Float64"](data=-0.375)),
        ("std_msgs/msg/Bool", M["std_msgs/msg/Bool"](data=True)),
        ("std_msgs/msg/MultiArrayDimension", dim[0]),
        ("std_msgs/msg/MultiArrayLayout", fma.layout),
        ("std_msgs/msg/Float64MultiArray", fma),
        ("sensor_msgs/msg/JointState", js),
        ("geometry_msgs/msg/Point", pose.position),
        ("geometry_msgs/msg/Quaternion", pose.orientation),
        ("geometry_msgs/msg/Pose", pose),
        ("geometry_msgs/msg/PoseStamped", M["geometry_msgs/msg/PoseStamped"](
            header=_header(frame="x"), pose=pose)),
        ("diagnostic_msgs/msg/KeyValue", status[0].values[1]),
        ("diagnostic_msgs/msg/DiagnosticStatus", status[0]),
        ("diagnostic_msgs/msg/DiagnosticArray", M["diagnostic_msgs/msg/DiagnosticArray"](
            header=_header(frame="y"), status=status)),
        ("rmw_dds_common/msg/ParticipantEntitiesInfo", pei),
        *_rcl_interfaces_samples(),
    ]


def _rcl_interfaces_samples():
    R = msgs.rcl_interfaces
    PV, P = R.msg.ParameterValue, R.msg.Parameter
    values = [PV(type=1, bool_value=True), PV(type=2, integer_value=-(2**62)),
              PV(type=3, double_value=5e-4), PV(type=4, string_value="corrected"),
              PV(type=5, byte_array_value=[b"\x00", b"\x7f", 7]),     # >127: see below
              PV(type=6, bool_array_value=[True, False, True]),
              PV(type=7, integer_array_value=[1, -2, 3]),
              PV(type=8, double_array_value=[0.5, -1.25]),
              PV(type=9, string_array_value=["a", "", "ünï"]), PV()]
    params = [P(name=f"p{i}", value=v) for i, v in enumerate(values)]
    desc = R.msg.ParameterDescriptor(
        name="limits.feedrate", type=3, description="mm/s", additional_constraints="> 0",
        read_only=True, floating_point_range=[R.msg.FloatingPointRange(
            from_value=0.0, to_value=500.0, step=0.5)])
    desc_int = R.msg.ParameterDescriptor(name="queue_size", type=2, dynamic_typing=True,
                                         integer_range=[R.msg.IntegerRange(
                                             from_value=1, to_value=64, step=1)])
    results = [R.msg.SetParametersResult(successful=True, reason=""),
               R.msg.SetParametersResult(successful=False, reason="Wrong parameter type")]
    listed = R.msg.ListParametersResult(names=["a.b", "c"], prefixes=["a"])
    S = R.srv
    return [
        ("rcl_interfaces/msg/ParameterValue", values[4]),
        ("rcl_interfaces/msg/Parameter", params[3]),
        ("rcl_interfaces/msg/FloatingPointRange", desc.floating_point_range[0]),
        ("rcl_interfaces/msg/IntegerRange", desc_int.integer_range[0]),
        ("rcl_interfaces/msg/ParameterDescriptor", desc),
        ("rcl_interfaces/msg/SetParametersResult", results[1]),
        ("rcl_interfaces/msg/ListParametersResult", listed),
        ("rcl_interfaces/msg/ParameterEvent", R.msg.ParameterEvent(
            stamp=M["builtin_interfaces/msg/Time"](sec=3, nanosec=4), node="/ns/planner_node",
            new_parameters=params[:2], changed_parameters=params[2:], deleted_parameters=[])),
        ("rcl_interfaces/msg/Log", R.msg.Log(
            stamp=M["builtin_interfaces/msg/Time"](sec=1, nanosec=2), level=R.msg.Log.WARN,
            name="planner_node", msg="job rejected", file="planner_node.py",
            function="on_curve", line=321)),
        ("rcl_interfaces/srv/GetParameters_Request", S.GetParameters.Request(names=["a", "b"])),
        ("rcl_interfaces/srv/GetParameters_Response", S.GetParameters.Response(values=values)),
        ("rcl_interfaces/srv/SetParameters_Request", S.SetParameters.Request(parameters=params)),
        ("rcl_interfaces/srv/SetParameters_Response", S.SetParameters.Response(results=results)),
        ("rcl_interfaces/srv/SetParametersAtomically_Request",
         S.SetParametersAtomically.Request(parameters=params[:1])),
        ("rcl_interfaces/srv/SetParametersAtomically_Response",
         S.SetParametersAtomically.Response(result=results[0])),
        ("rcl_interfaces/srv/ListParameters_Request",
         S.ListParameters.Request(prefixes=["limits"], depth=2)),
        ("rcl_interfaces/srv/ListParameters_Response", S.ListParameters.Response(result=listed)),
        ("rcl_interfaces/srv/DescribeParameters_Request",
         S.DescribeParameters.Request(names=["x"])),
        ("rcl_interfaces/srv/DescribeParameters_Response",
         S.DescribeParameters.Response(descriptors=[desc, desc_int])),
        ("rcl_interfaces/srv/GetParameterTypes_Request", S.GetParameterTypes.Request(names=[])),
        ("rcl_interfaces/srv/GetParameterTypes_Response",
         S.GetParameterTypes.Response(types=[3, 2, 0])),
    ]


SAMPLES = _samples()


def _plain(v):
    """Comparable form of our or rosbags' values (arrays -> lists, byte -> int)."""
    if isinstance(v, (bytes, bytearray)):
        return v[0] if len(v) == 1 else list(v)       # rclpy `byte` scalar is 1-byte bytes
    if isinstance(v, (list, tuple, array.array, np.ndarray)):
        return [_plain(x) for x in v]
    if hasattr(v, "__dataclass_fields__"):
        return {k: _plain(getattr(v, k)) for k in v.__dataclass_fields__ if k != "__msgtype__" and not k.isupper()}
    if isinstance(v, (np.integer, np.floating)):
        return v.item()
    return v


def test_every_required_type_is_covered():
    required = {"builtin_interfaces/msg/Time", "std_msgs/msg/Header", "std_msgs/msg/String",
                "std_msgs/msg/Float64", "std_msgs/msg/Bool",
                "std_msgs/msg/Float64MultiArray", "std_msgs/msg/MultiArrayLayout",
                "std_msgs/msg/MultiArrayDimension", "sensor_msgs/msg/JointState",
                "geometry_msgs/msg/Point", "geometry_msgs/msg/Quaternion",
                "geometry_msgs/msg/Pose", "geometry_msgs/msg/PoseStamped",
                "diagnostic_msgs/msg/KeyValue", "diagnostic_msgs/msg/DiagnosticStatus",
                "diagnostic_msgs/msg/DiagnosticArray"}
    assert required <= {t for t, _ in SAMPLES}


@pytest.mark.parametrize("typename,msg", SAMPLES, ids=[t for t, _ in SAMPLES])
def test_bytes_roundtrip_through_rosbags(typename, msg):
    data = msgs.serialize(msg)
    assert data[:4] == b"\x00\x01\x00\x00"                     # XCDR1, little endian
    theirs = TS.deserialize_cdr(data, typename)
    assert _plain(theirs) == _plain(msg)
    assert bytes(TS.serialize_cdr(theirs, typename)) == data
    # ...and our decoder reads rosbags' bytes back to the same values
    assert _plain(msgs.deserialize(bytes(TS.serialize_cdr(theirs, typename)), typename)) == \
        _plain(msg)
    # the transport pads samples to 4 bytes like Cyclone's own writer; still readable
    padded = data + bytes(-len(data) % 4)
    assert _plain(TS.deserialize_cdr(padded, typename)) == _plain(msg)


@pytest.mark.parametrize("typename", ["std_msgs/msg/String", "sensor_msgs/msg/JointState",
                                      "geometry_msgs/msg/PoseStamped",
                                      "std_msgs/msg/Float64MultiArray"])
def test_codec_matches_cyclone_serializer(typename):
    """Third opinion: Cyclone's own IdlStruct serializer gives the same bytes."""
    msg = dict(SAMPLES)[typename]
    if typename == "sensor_msgs/msg/JointState":
        msg.position = list(msg.position)
        msg.velocity = list(msg.velocity)
    assert msg.serialize() == msgs.serialize(msg)


def test_defaults_follow_rclpy():
    q = msgs.geometry_msgs.msg.Quaternion()
    assert (q.x, q.y, q.z, q.w) == (0.0, 0.0, 0.0, 1.0)
    js = msgs.sensor_msgs.msg.JointState()
    assert js.header.stamp.sec == 0 and js.header.frame_id == "" and list(js.position) == []
    js2 = msgs.sensor_msgs.msg.JointState()
    js.name.append("a")
    assert js2.name == []                                      # no shared mutable defaults
    D = msgs.diagnostic_msgs.msg.DiagnosticStatus
    assert (D.OK, D.WARN, D.ERROR, D.STALE) == (b"\x00", b"\x01", b"\x02", b"\x03")
    assert D().level == b"\x00"


def test_definitions_match_rosbags_fields():
    """Field names and order equal rosbags' Jazzy definitions."""
    for typename, fields in msgs.SPECS.items():
        theirs = [name for name, _ in TS.fielddefs[typename][1]]
        assert [f.name for f in fields] == theirs, typename


def test_typehash_constants_equal_rosbags():
    for typename, value in msgs.TYPE_HASHES.items():
        if typename.startswith("rmw_dds_common/"):
            continue
        assert TS.hash_rihs01(typename) == value, typename
    assert msgs.TYPE_HASHES["sensor_msgs/msg/JointState"] == \
        "RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e"


def test_byte_is_an_octet_on_the_wire():
    """`byte` is an octet: 0xff goes out as 0xff (rosbags shows it as int8 -1, rclpy as b'\\xff')."""
    pv = msgs.rcl_interfaces.msg.ParameterValue(type=5, byte_array_value=[b"\xff", 200])
    data = msgs.serialize(pv)
    theirs = TS.deserialize_cdr(data, "rcl_interfaces/msg/ParameterValue")
    assert np.asarray(theirs.byte_array_value).view(np.uint8).tolist() == [255, 200]
    assert msgs.deserialize(data, "rcl_interfaces/msg/ParameterValue").byte_array_value == \
        [b"\xff", b"\xc8"]
    assert bytes(TS.serialize_cdr(theirs, "rcl_interfaces/msg/ParameterValue")) == data


def test_service_typehashes_are_rosidls():
    """rosidl_generator_c's generated get_parameters__description.c (Jazzy) holds these."""
    assert msgs.TYPE_HASHES["rcl_interfaces/srv/GetParameters_Request"] == \
        "RIHS01_135a9e1c3d7cebef792f6687d7ddf99949b21a0bd9a320d863a9110a3f5cf4d6"
    assert msgs.TYPE_HASHES["rcl_interfaces/srv/GetParameters_Response"] == \
        "RIHS01_9fa773b46e39cc5d02db6224d8fd520bb9caeeffc2b27c96c1e59431baba9f2a"
    assert msgs.TYPE_HASHES["rcl_interfaces/msg/ParameterValue"] == \
        "RIHS01_115fc089a387e23c7ecd3525c9189c379109119d6ab82e8dfbde0fdf6a7f9b68"
    for typename in msgs.TYPE_HASHES:
        assert typename in msgs.REGISTRY, typename


def test_graph_typehashes_are_rosidls():
    """rosidl types Gid's `char[16]` as uint8[16]; rosbags with that substitution reproduces
    the hashes in rmw_dds_common's generated code, which are our constants."""
    ts = get_typestore(Stores.ROS2_JAZZY)
    assert ts.hash_rihs01("rmw_dds_common/msg/Gid") != msgs.TYPE_HASHES["rmw_dds_common/msg/Gid"]
    del ts.fielddefs["rmw_dds_common/msg/Gid"]
    ts.register(get_types_from_msg("uint8[16] data", "rmw_dds_common/msg/Gid"))
    for typename in ("rmw_dds_common/msg/Gid", "rmw_dds_common/msg/NodeEntitiesInfo",
                     "rmw_dds_common/msg/ParticipantEntitiesInfo"):
        assert ts.hash_rihs01(typename) == msgs.TYPE_HASHES[typename]


def test_dds_type_names():
    assert dds_type_name("sensor_msgs/msg/JointState") == "sensor_msgs::msg::dds_::JointState_"
    assert ros_type_from_dds("sensor_msgs::msg::dds_::JointState_") == "sensor_msgs/msg/JointState"
    assert ros_type_from_dds("DCPSParticipant") is None
    for typename, cls in msgs.REGISTRY.items():
        assert cls.__idl_typename__ == dds_type_name(typename)
    with pytest.raises(ValueError):
        dds_type_name("JointState")


def test_dds_topic_names():
    assert dds_topic_name("/ns/joint_states") == "rt/ns/joint_states"
    assert ros_topic_name("rt/ns/joint_states") == "/ns/joint_states"
    assert ros_topic_name("ros_discovery_info") is None
    with pytest.raises(ValueError):
        dds_topic_name("relative")


def test_decoder_rejects_big_endian():
    with pytest.raises(ValueError):
        msgs.deserialize(b"\x00\x00\x00\x00" + bytes(8), "builtin_interfaces/msg/Time")


@pytest.mark.parametrize("typename", [t for t, _ in SAMPLES if "/srv/" in t])
def test_service_samples_are_the_request_header_then_the_message(typename):
    """rmw_cyclonedds' request/reply sample: {uint64 guid; int64 seq} and the message, in one
    CDR stream (rosbags serializes the message; the 16 header bytes keep its alignment)."""
    from nurbs_interp_ros.ros.transport.embedded.service import frame, unframe
    msg = dict(SAMPLES)[typename]
    guid, seq = 0xD68C_B72A_68CC_4BAB, 2**40 + 3
    data = frame(guid, seq, msg)
    theirs = bytes(TS.serialize_cdr(TS.deserialize_cdr(msgs.serialize(msg), typename), typename))
    assert data == theirs[:4] + guid.to_bytes(8, "little") + seq.to_bytes(8, "little") + theirs[4:]
    g, s, back = unframe(data, typename)
    assert (g, s) == (guid, seq) and _plain(back) == _plain(msg)
    # Cyclone's own serializer of the DDS topic type (header fields + message fields) agrees
    wire = msgs.service_wire_class(typename)
    assert wire.__idl_typename__ == dds_type_name(typename)
    fields = {k: _ints_for_bytes(getattr(msg, k)) for k in msg.__dataclass_fields__}
    assert wire(guid=guid, seq=seq, **fields).serialize() == data


def _ints_for_bytes(v):
    """A copy with `byte` items as ints (Cyclone's serializer takes no 1-byte bytes)."""
    import copy
    if isinstance(v, list):
        return [x[0] if isinstance(x, bytes) else _ints_for_bytes(x) for x in v]
    if hasattr(v, "__dataclass_fields__"):
        v = copy.copy(v)
        for k in v.__dataclass_fields__:
            setattr(v, k, _ints_for_bytes(getattr(v, k)))
    return v

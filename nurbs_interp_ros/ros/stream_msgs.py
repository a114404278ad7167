"""The three messages planner_node publishes per setpoint, made once per job and refilled:
``joint_setpoints`` (JointState, names set), ``tool_setpoint`` (PoseStamped, frame and the
pen-down orientation set) and ``feed`` (Float64MultiArray, layout ``u,s,v,a,j``)."""
from __future__ import annotations

from .setpoints import quat_xyzw

__all__ = ["FEED_LABEL", "stream_messages"]

FEED_LABEL = "u,s,v,a,j"


def stream_messages(ros, joint_names, frame_id: str, rotation):
    """(JointState, PoseStamped, Float64MultiArray) ready to be filled per setpoint."""
    js, tool, feed = (ros.sensor_msgs.msg.JointState(), ros.geometry_msgs.msg.PoseStamped(),
                      ros.std_msgs.msg.Float64MultiArray())
    js.name = list(joint_names)
    tool.header.frame_id = frame_id
    o = tool.pose.orientation
    o.x, o.y, o.z, o.w = quat_xyzw(rotation)
    dim = ros.std_msgs.msg.MultiArrayDimension()
    dim.label, dim.size, dim.stride = FEED_LABEL, 5, 5
    feed.layout.dim = [dim]
    return js, tool, feed

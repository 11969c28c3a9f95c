"""ROS messages of the physical catheter: tip_pose, backbone, contact_state, markers (no rclpy)."""

import numpy as np
from geometry_msgs.msg import Point, Pose, PoseStamped, Quaternion, Vector3
from nav_msgs.msg import Path
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker

from catheter_common.names import FRAME_BASE
from catheter_kinematics.model import quaternion_from_rotation, quaternions_from_rotations
from catheter_msgs.msg import ContactPoint, ContactState

CONTACT_MARKER_SCALE = 0.0015   # m, the sphere at a contact
FORCE_FOR_RED = 0.2             # N: a contact this hard is drawn red, a light one yellow


def _pose(position, rotation):
    x, y, z, w = quaternion_from_rotation(rotation)
    return Pose(position=Point(x=float(position[0]), y=float(position[1]), z=float(position[2])),
                orientation=Quaternion(x=x, y=y, z=z, w=w))


def tip_pose_message(pose, stamp):
    message = PoseStamped(pose=_pose(pose[:3, 3], pose[:3, :3]))
    message.header.stamp, message.header.frame_id = stamp, FRAME_BASE
    return message


class BackboneMessages:
    """nav_msgs/Path of the centreline, base to tip, each pose's z axis along its link.

    One Path, built once and restamped: a pose per link at 100 Hz would
    otherwise be most of sim_node's time in message construction.
    """

    def __init__(self):
        self.message = Path()
        self.message.header.frame_id = FRAME_BASE

    def update(self, points, frames, stamp):
        message = self.message
        if len(message.poses) != len(points):
            message.poses = [PoseStamped() for _ in points]
        message.header.stamp = stamp
        orientations = quaternions_from_rotations(frames).tolist()
        for pose, point, (x, y, z, w) in zip(message.poses, np.asarray(points, dtype=float).tolist(), orientations):
            pose.header = message.header
            position, orientation = pose.pose.position, pose.pose.orientation
            position.x, position.y, position.z = point
            orientation.x, orientation.y, orientation.z, orientation.w = x, y, z, w
        return message


def contact_state_message(contacts, stamp):
    message = ContactState()
    message.header.stamp, message.header.frame_id = stamp, FRAME_BASE
    for c in contacts:
        message.contacts.append(ContactPoint(
            position=Point(x=float(c.position[0]), y=float(c.position[1]), z=float(c.position[2])),
            normal=Vector3(x=float(c.normal[0]), y=float(c.normal[1]), z=float(c.normal[2])),
            force=float(c.force), penetration=float(c.penetration), wall=c.wall, link=int(c.link)))
    forces = [c.force for c in contacts]
    message.total_force = float(np.sum(forces)) if forces else 0.0
    message.max_force = float(np.max(forces)) if forces else 0.0
    message.max_penetration = float(max((c.penetration for c in contacts), default=0.0))
    return message


def contact_markers(contacts, stamp):
    """One sphere list (namespace ``contacts``) coloured by force; an empty one clears the view."""
    marker = Marker(ns='contacts', id=0, type=Marker.SPHERE_LIST, action=Marker.ADD)
    marker.header.stamp, marker.header.frame_id = stamp, FRAME_BASE
    marker.pose.orientation.w = 1.0
    marker.scale = Vector3(x=CONTACT_MARKER_SCALE, y=CONTACT_MARKER_SCALE, z=CONTACT_MARKER_SCALE)
    for c in contacts:
        marker.points.append(Point(x=float(c.position[0]), y=float(c.position[1]), z=float(c.position[2])))
        hard = min(1.0, c.force / FORCE_FOR_RED)
        marker.colors.append(ColorRGBA(r=1.0, g=float(1.0 - hard), b=0.0, a=0.9))
    return [marker]

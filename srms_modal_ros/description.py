"""``robot_description``: the arm's URDF (srms_core.api.urdf) on a latched topic.

std_msgs/String, RELIABLE + TRANSIENT_LOCAL, depth 1, as robot_state_publisher
publishes it: a subscriber with the same durability gets the current description
whenever it joins. Regenerated from the arm parameters, the joint names and the
base frame; published again only when the text changes.
"""
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String

from srms_core.api.urdf import arm_urdf

LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL, reliability=ReliabilityPolicy.RELIABLE)


class RobotDescription:
    """Publisher of ``robot_description`` for a node with ``joints`` and ``frame_id`` parameters."""

    def __init__(self, node, topic: str = "robot_description"):
        self._pub = node.create_publisher(String, topic, LATCHED)
        self.text = None

    def update(self, arm, values) -> bool:
        """Publish the URDF of ``arm`` with ``values['joints']`` / ``values['frame_id']`` if it changed."""
        text = arm_urdf(arm, values["joints"], values["frame_id"])
        if text == self.text:
            return False
        self.text = text
        self._pub.publish(String(data=text))
        return True

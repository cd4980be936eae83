"""`ros2:/topic` — std_msgs/String with the command JSON, through rclpy when it imports.

ROS 2 discovery has no master to lose, so unlike the ROS 1 sink this needs no supervisor; a
latched topic is the transient-local durability QoS.
"""

from __future__ import annotations

from typing import Any

from miburi.errors import MiburiError
from miburi.ros.names import check_topic

from .messages import encode


class Ros2Sink:
    def __init__(self, topic: str, *, node: str = "miburi", latch: bool = False, queue_size: int = 10) -> None:
        self.name = "ros2:" + check_topic(topic, f"sink 'ros2:{topic}'")
        try:
            import rclpy
            from rclpy.qos import DurabilityPolicy, QoSProfile
            from std_msgs.msg import String
        except ImportError as exc:
            raise MiburiError(f"sink {self.name}: rclpy is not importable ({exc}); source your ROS 2 setup") from None
        self._rclpy, self._String = rclpy, String
        self._owns = not rclpy.ok()
        if self._owns:
            rclpy.init()
        qos = QoSProfile(depth=queue_size)
        if latch:
            qos.durability = DurabilityPolicy.TRANSIENT_LOCAL
        self.node = rclpy.create_node(node)
        self.pub = self.node.create_publisher(String, topic, qos)

    def send(self, message: dict[str, Any]) -> bool:
        self.pub.publish(self._String(data=encode(message)))
        return True

    def close(self) -> None:
        self.node.destroy_node()
        if self._owns and self._rclpy.ok():
            self._rclpy.shutdown()

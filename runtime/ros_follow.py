"""The follower's ROS 1 topics: the velocity command as ``geometry_msgs/Twist`` and the track as
``geometry_msgs/PointStamped``.

``cmd_vel`` carries ``linear.x = v`` (m/s forward) and ``angular.z = ω`` (rad/s counter-clockwise), what
a differential-drive base driver (``diff_drive_controller``, a TurtleBot or a Pioneer's ``RosAria``)
takes; every frame gets one, a stop included, so a base with a command time-out keeps hearing from the
follower. The track is published on ``person`` while there is one, as the body axis on the floor in the
base frame (``frame_id`` ``base_link``: x forward, y left, z up, REP 103; z = 0). The messages come
from Debian's ``python3-geometry-msgs`` (or a ROS install), found as :func:`runtime.ros.import_rospy`
finds ``rospy``.
"""

from .errors import MissingDependency
from .ros import import_rospy, init_node


def import_geometry_msgs():
    """``(Twist, PointStamped)`` from ``geometry_msgs.msg``."""
    import_rospy()  # puts Debian's packages on the path where the environment has none
    try:
        from geometry_msgs.msg import PointStamped, Twist
    except ImportError:
        raise MissingDependency(
            "geometry_msgs", None, "the follower's ROS topics", "apt install python3-geometry-msgs (Debian)"
        ) from None
    return Twist, PointStamped


class RosFollowPublisher:
    """Publishes :class:`~diffprocam.control.VelocityCommand` s on ``cmd_topic`` and tracks on
    ``person_topic``; ``frame_id`` names the base frame of the points."""

    def __init__(self, cmd_topic: str = "cmd_vel", person_topic: str = "person", frame_id: str = "base_link",
                 master_timeout_s: float = 10.0, log=None):  # fmt: skip
        rospy, _ = import_rospy()
        self._Twist, self._PointStamped = import_geometry_msgs()
        init_node("diffprocam_follower", master_timeout_s, log)
        self._rospy, self.frame_id = rospy, frame_id
        self._cmd = rospy.Publisher(cmd_topic, self._Twist, queue_size=1)
        self._person = rospy.Publisher(person_topic, self._PointStamped, queue_size=1)
        self.commands = self.points = 0

    def publish(self, command, person=None) -> None:
        """One frame: the command, and the person's ``(x, y)`` in the base frame when tracked."""
        twist = self._Twist()
        twist.linear.x, twist.angular.z = float(command.v), float(command.omega)
        self._cmd.publish(twist)
        self.commands += 1
        if person is not None:
            point = self._PointStamped()
            point.header.stamp = self._rospy.Time.now()
            point.header.frame_id = self.frame_id
            point.point.x, point.point.y, point.point.z = float(person[0]), float(person[1]), 0.0
            self._person.publish(point)
            self.points += 1

    def close(self) -> None:
        self._cmd.unregister()
        self._person.unregister()

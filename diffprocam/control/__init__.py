"""Control laws: how the robot moves given what it perceives.

The follower that keeps a tracked person on a target circle, the laser corridor that slows, stops or steers
around obstacles, and position-based visual servoing of a gripper. Pure functions of the state they are
given (jittable where natural); the runtime sends their commands to the robot.
"""

from ._corridor import CorridorConfig as CorridorConfig
from ._corridor import CorridorResult as CorridorResult
from ._corridor import corridor_check as corridor_check
from ._corridor import in_corridor as in_corridor
from ._corridor import scan_points as scan_points
from ._follower import FollowerConfig as FollowerConfig
from ._follower import VelocityCommand as VelocityCommand
from ._follower import follow_command as follow_command
from ._follower import follow_velocity as follow_velocity
from ._follower import follower_command as follower_command
from ._follower import limit_acceleration as limit_acceleration
from ._follower import target_point as target_point
from ._pbvs import FiducialTracker as FiducialTracker
from ._pbvs import PbvsGains as PbvsGains
from ._pbvs import SimulatedGripper as SimulatedGripper
from ._pbvs import Target as Target
from ._pbvs import fiducial_grid as fiducial_grid
from ._pbvs import kabsch as kabsch
from ._pbvs import pbvs_velocity as pbvs_velocity
from ._pbvs import pose_error as pose_error
from ._pbvs import reconstruct_target as reconstruct_target
from ._pbvs import rotation_angle_deg as rotation_angle_deg
from ._pbvs import triangulate as triangulate

"""Control laws: how the robot moves given what it perceives.

The follower that keeps a tracked person on a target circle, the laser corridor that slows, stops or steers
around obstacles, and position-based visual servoing of a gripper. Pure functions of the state they are
given (jittable where natural); the runtime sends their commands to the robot.
"""

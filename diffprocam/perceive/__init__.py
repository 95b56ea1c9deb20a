"""Perception: what the robot sees of its user and its world, from depth and colour images.

The projection surface and the touches on it, the person a mobile robot follows, and the salient objects
a stereo rig spotlights and matches between its cameras. Functions over arrays and the model pytrees;
nothing here opens a device or starts a thread (``runtime`` does). Each capability is a private module
behind this face.
"""

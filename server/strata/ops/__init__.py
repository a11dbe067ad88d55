"""Stateless numerics (numpy / torch / OpenCV / open3d): no file I/O, no environment reads."""

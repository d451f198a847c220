"""cdpr-gym: a dual cable-driven parallel robot teleoperation master and its bimanual follower."""

__version__ = "0.1.0"

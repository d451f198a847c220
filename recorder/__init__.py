"""The LeRobot v3.0 recorder: schema (keys, features, fact columns), lerobot_compat (lerobot's internals), files
(the dataset on disk: check, recover), lock, writer, env, sources, session (the record loop), dataset (reading),
replay, parallel (shards and merge). RecorderError is every module's one-line error."""

from cdpr_gym.errors import DatasetError

__all__ = ["RecorderError"]


class RecorderError(DatasetError):
    """A dataset could not be written or opened as asked; the message says what and where."""

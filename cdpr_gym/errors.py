"""The project's own errors. The `cdpr` CLI prints any of them as one line (`cdpr <cmd>: <message>`, exit 2);
everything else is a bug and keeps its traceback. Messages start with the field, file or device they name."""

from __future__ import annotations

__all__ = ["CdprError", "ConfigError", "ValidationError", "UnknownNameError", "DeviceError", "DatasetError"]


class CdprError(Exception):
    """Base of the project's own errors."""


class ConfigError(CdprError, ValueError):
    """A config file or value is wrong; the message starts with the file or the field's dotted name."""


class ValidationError(CdprError, ValueError):
    """An argument or action is out of its domain; the message starts with its name."""


class UnknownNameError(ValidationError):
    """A task, camera, policy or other name is not one of the choices (the message lists them)."""


class DeviceError(CdprError, RuntimeError):
    """A master device (bus, port, motor, emulator) failed or refused a command."""


class DatasetError(CdprError, RuntimeError):
    """A dataset is missing, damaged or does not fit the request; nothing was changed on disk."""

"""The one exception of the run config."""

from __future__ import annotations


class ConfigError(ValueError):
    """A config file or option that cannot be used; the message says which and why."""

"""The config vocabulary every module may use, below all of them: :class:`ConfigError` (a bad
value, one line), :func:`plain` (an OmegaConf node as plain Python), :func:`leaves`."""

from __future__ import annotations

from typing import Any

from omegaconf import OmegaConf


class ConfigError(ValueError):
    """A config value is invalid. ``str(err)`` is one line: ``key=value: reason``."""

    def __init__(self, key: str, value: Any, reason: str):
        self.key, self.value, self.reason = key, value, reason
        super().__init__(f"{key}={value!r}: {reason}")


def plain(value: Any) -> Any:
    """``value`` as plain lists / dicts if it is an OmegaConf node, else unchanged."""
    return OmegaConf.to_container(value) if OmegaConf.is_config(value) else value


def leaves(node: Any, prefix: str = "") -> dict:
    """{dotted key: value} of every leaf of a nested dict (lists are leaves)."""
    if isinstance(node, dict):
        out = {}
        for k, v in node.items():
            out |= leaves(v, f"{prefix}.{k}" if prefix else str(k))
        return out
    return {prefix: node}

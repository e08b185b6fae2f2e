"""Former home of the run settings, now :mod:`rlpomcp.rl.settings` (a checkpoint's settings belong with the
checkpoint, in the ``rl`` layer that inference reads them from); kept importable for branches written
against it."""

from rlpomcp.rl.settings import (
    FIXED_EPISODE_FIELDS,
    SETTINGS_FILE,
    SETTINGS_FORMAT,
    RunSettings,
    episode_config_for,
    file_sha256,
    find_settings_file,
    git_commit,
    read_settings,
    resolve_method,
    write_settings,
)

__all__ = [
    "FIXED_EPISODE_FIELDS",
    "SETTINGS_FILE",
    "SETTINGS_FORMAT",
    "RunSettings",
    "episode_config_for",
    "file_sha256",
    "find_settings_file",
    "git_commit",
    "read_settings",
    "resolve_method",
    "write_settings",
]

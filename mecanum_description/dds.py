"""The suite's Fast DDS profile: where it is, and putting it in force for a process.

``config/fastdds_profile.xml`` shortens the heartbeat period (50 ms instead of Fast DDS's 3 s)
and the NACK and heartbeat response delays of every reliable writer and reader, so a reliable
sample lost on a lossy link is resent within tens of milliseconds instead of seconds. It changes
no QoS: those come from :mod:`mecanum_description.interfaces`. Fast DDS reads the file named by
``FASTRTPS_DEFAULT_PROFILES_FILE`` when a process creates its first participant, so
:func:`use_profile` must run before ``rclpy.init()``. Pure: no rclpy.
"""

from __future__ import annotations

import os
from collections.abc import MutableMapping
from pathlib import Path

PROFILE_FILE = Path(__file__).resolve().parent / "config" / "fastdds_profile.xml"
"""The profile shipped with the package."""

PROFILE_VARIABLES = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")
"""Variables Fast DDS reads a profile file from (2.x, which Jazzy ships; 3.x)."""


def use_profile(environ: MutableMapping[str, str] | None = None) -> str:
    """Point Fast DDS at the suite's profile, unless the user chose a profile file already.

    Args:
        environ: The environment to change (default: this process's ``os.environ``; a launch
            file or a test passes a child's environment).

    Returns:
        The profile file in force: the user's (from either variable), else :data:`PROFILE_FILE`.
    """
    env = os.environ if environ is None else environ
    for name in PROFILE_VARIABLES:
        chosen = env.get(name, "")
        if chosen:
            return chosen
    env[PROFILE_VARIABLES[0]] = str(PROFILE_FILE)
    return str(PROFILE_FILE)


def profile_environment(environ: MutableMapping[str, str] | None = None) -> dict[str, str]:
    """The variable to set for the suite's profile, or nothing when the user chose a file.

    For launch files (``SetEnvironmentVariable``): ``environ`` is left unchanged.
    """
    probe = dict(os.environ if environ is None else environ)
    before = dict(probe)
    use_profile(probe)
    return {k: v for k, v in probe.items() if before.get(k) != v}

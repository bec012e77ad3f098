"""A ROS domain of its own for each run on a host, however many workers run there.

DDS joins every participant of one ``ROS_DOMAIN_ID`` on a machine into one graph: two runs in
one domain would hear each other's ``/clock`` and commands. IDs 0-101 are all a host has, so
they are leased, not drawn: each run holds an exclusive ``flock`` on ``<tmp>/mecanum-ros-domain/
<id>.lock`` for as long as it runs. A killed run (time-out, crash) loses its lock with its
process, so no ID is ever leaked. Discovery stays on the host (``ROS_AUTOMATIC_DISCOVERY_RANGE
=LOCALHOST``): runs on other hosts never meet, whatever their IDs.

Pure: standard library only (POSIX).
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import random
import tempfile
import time
from collections.abc import Iterator, Sequence
from pathlib import Path

from mecanum_bringup.errors import RunError

DOMAIN_IDS = range(1, 102)
"""IDs a lease may take (0 is left to interactive use, as ``ros2`` tools default to it)."""


def lock_dir() -> Path:
    """Where the lock files live (one directory per host, shared by every user of it)."""
    return Path(tempfile.gettempdir()) / "mecanum-ros-domain"


@contextlib.contextmanager
def leased_domain(
    *, wait_s: float = 60.0, directory: Path | None = None, ids: Sequence[int] = DOMAIN_IDS
) -> Iterator[int]:
    """Hold a ROS domain ID no other run on this host holds; set it in the environment.

    ``ROS_DOMAIN_ID`` and ``ROS_AUTOMATIC_DISCOVERY_RANGE`` are set for the block (rclpy reads
    them when a context starts) and restored after it.

    Args:
        wait_s: How long to wait when every ID is taken, s.
        directory: Lock directory (default :func:`lock_dir`).
        ids: The IDs to lease from.

    Raises:
        RunError: No ID became free within ``wait_s``.
    """
    folder = directory or lock_dir()
    folder.mkdir(parents=True, exist_ok=True)
    with contextlib.suppress(OSError):
        folder.chmod(0o1777)  # every user of the host leases from the same set
    order = list(ids)
    random.SystemRandom().shuffle(order)  # leases of parallel starters rarely race for one file
    deadline = time.monotonic() + wait_s
    while True:
        for domain_id in order:
            fd = os.open(folder / f"{domain_id}.lock", os.O_RDWR | os.O_CREAT, 0o666)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                os.close(fd)
                continue
            saved = {
                k: os.environ.get(k) for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")
            }
            os.environ["ROS_DOMAIN_ID"] = str(domain_id)
            os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
            try:
                yield domain_id
            finally:
                for key, value in saved.items():
                    if value is None:
                        os.environ.pop(key, None)
                    else:
                        os.environ[key] = value
                os.close(fd)  # releases the lock
            return
        if time.monotonic() > deadline:
            msg = f"no free ROS domain ID on this host within {wait_s:g} s ({len(order)} in use)"
            raise RunError(msg)
        time.sleep(0.2)

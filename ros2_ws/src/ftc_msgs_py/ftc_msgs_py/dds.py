"""Keep DDS on this machine and give each run a domain of its own.

See ``shared/dds/README.md``: with ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``
discovery is unicast on loopback and data goes through shared memory. Every
entry point calls :func:`ensure_local_dds` before creating an rclpy context; it
also points Fast DDS at this package's ``fastdds_profiles.xml`` (reliable writers
heartbeat every 100 ms instead of 3 s, so a node that ends has its last messages
acknowledged in about 0.1 s, not 3 s).

:func:`claim_free_domain` picks a ``ROS_DOMAIN_ID`` that no other process of
this project on the machine holds, by an exclusive ``flock`` on a lock file
per id, held until the process exits (children inherit the environment, not
the lock, and that is what is wanted: the claimant outlives its children).
"""

from __future__ import annotations

import fcntl
import os
import random
import tempfile
from pathlib import Path

__all__ = ["ensure_local_dds", "claim_free_domain", "release_domain", "DOMAIN_RANGE",
           "PROFILES_FILE", "ENV_VARS", "adopt"]

#: Domain ids usable with the default port mapping (0-101); 0 is left to users.
DOMAIN_RANGE = range(1, 102)

#: Fast DDS's default-profile file for every process of the project (see the file's comment).
PROFILES_FILE = Path(__file__).with_name("fastdds_profiles.xml")
_PROFILES_VAR = "FASTRTPS_DEFAULT_PROFILES_FILE"  # the name Fast DDS 2.14 (Jazzy) reads
#: The variables this module sets: what a process copies into its own environment when it
#: joins the children it starts (:func:`adopt`).
ENV_VARS = ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE", _PROFILES_VAR)

_held: dict[int, int] = {}  # domain id -> fd of the lock this process holds


def ensure_local_dds(environ=os.environ) -> None:
    """Set ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and Fast DDS's default-profile
    file (:data:`PROFILES_FILE`), each unless the user set it.

    Under LOCALHOST, rmw_fastrtps (Jazzy) installs its own transports (shared
    memory for data, UDPv4 to 127.0.0.1 for discovery): ``FASTDDS_BUILTIN_TRANSPORTS``
    and XML transport profiles are silently ignored, and
    ``RMW_FASTRTPS_PUBLICATION_MODE=ASYNCHRONOUS`` (default synchronous) made the
    round trip and the controller's CPU worse (docs/benchmarks.md, third session).
    """
    environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    if not environ.get(_PROFILES_VAR, "").strip() and PROFILES_FILE.is_file():
        environ[_PROFILES_VAR] = str(PROFILES_FILE)


def adopt(env: dict) -> None:
    """Make this process's DDS settings those of ``env`` (before it creates an rclpy
    context), for a process that takes part in the domain it gave its children."""
    os.environ.update({k: env[k] for k in ENV_VARS if env.get(k)})


def _lock_dir() -> Path:
    d = Path(tempfile.gettempdir()) / "ftc_ros_domains"
    d.mkdir(mode=0o777, exist_ok=True)
    return d


def claim_free_domain(environ=os.environ, *, respect_user: bool = True) -> int:
    """Claim a free domain id, export it as ``ROS_DOMAIN_ID`` and return it.

    With ``respect_user`` a ``ROS_DOMAIN_ID`` already in the environment is
    kept (and returned) as the user's choice.
    """
    ensure_local_dds(environ)
    if respect_user and environ.get("ROS_DOMAIN_ID", "").strip():
        return int(environ["ROS_DOMAIN_ID"])
    ids = [d for d in DOMAIN_RANGE if d not in _held]
    random.SystemRandom().shuffle(ids)
    lock_dir = _lock_dir()
    for domain in ids:
        fd = os.open(lock_dir / f"{domain}.lock", os.O_CREAT | os.O_RDWR, 0o666)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            continue
        _held[domain] = fd
        environ["ROS_DOMAIN_ID"] = str(domain)
        return domain
    raise RuntimeError(f"no free ROS_DOMAIN_ID in {DOMAIN_RANGE.start}..{DOMAIN_RANGE.stop - 1}")


def release_domain(domain: int) -> None:
    """Give back a domain claimed by :func:`claim_free_domain` (no-op otherwise)."""
    fd = _held.pop(domain, None)
    if fd is not None:
        os.close(fd)

"""What a job may use of the machine: threads capped to its cores, memory checked before a job starts."""

from __future__ import annotations

import logging
import os
from collections.abc import MutableMapping
from typing import Any

log = logging.getLogger(__name__)


def headless_gl(env: MutableMapping[str, str] = os.environ) -> None:
    """Headless rendering unless the caller chose otherwise: MUJOCO_GL osmesa, PyOpenGL on the same
    platform. Must run before mujoco is first imported (it reads MUJOCO_GL then)."""
    env.setdefault("MUJOCO_GL", "osmesa")
    env.setdefault("PYOPENGL_PLATFORM", env["MUJOCO_GL"])


def machine_cores() -> int:
    """CPU cores this process may run on (its affinity mask, else the machine's count)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def job_threads(config: dict[str, Any], section: str | None = None) -> int:
    """Threads a job of `section` uses: the section's `threads` knob when > 0, else `run.threads`;
    never more than the machine's cores (a larger value is lowered, with a warning)."""
    own = int((config.get(section) or {}).get("threads", 0) or 0) if section else 0
    wanted = own or int(config["run"]["threads"])
    cores = machine_cores()
    if wanted > cores:
        log.warning("%s.threads = %d is more than this machine's %d cores: using %d",
                    section if own else "run", wanted, cores, cores)
        return cores
    return max(1, wanted)


def available_memory() -> int | None:
    """Bytes of memory available for new work (MemAvailable of /proc/meminfo; None where unknown)."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        return None
    return None


def gib(n: float) -> str:
    return f"{n / 2**30:.1f} GiB"

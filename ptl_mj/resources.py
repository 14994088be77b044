"""What the machine can give a run: the memory still available (Linux: MemAvailable within the
cgroup's limit). Checks that refuse a run too large for memory (an episode's length, a network's
size, a baseline's buffers) ask here, before anything is allocated."""

from __future__ import annotations

import os


def available_memory() -> int | None:
    """Bytes of memory this process can still allocate, as far as the OS says (Linux: MemAvailable,
    within the cgroup's limit); None if unknown."""
    found = []
    try:
        with open("/proc/meminfo") as f:
            found += [int(line.split()[1]) * 1024 for line in f if line.startswith("MemAvailable:")]
    except (OSError, ValueError, IndexError):
        try:
            found.append(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
        except (ValueError, OSError, AttributeError):
            pass
    try:
        with open("/sys/fs/cgroup/memory.max") as f:
            limit = f.read().strip()
        with open("/sys/fs/cgroup/memory.current") as f:
            used = int(f.read().strip())
        if limit != "max":
            found.append(max(int(limit) - used, 0))
    except (OSError, ValueError):
        pass
    return min(found) if found else None


def format_bytes(n: float) -> str:
    """``n`` bytes as ``1.5 GB``, ``300 kB``."""
    for unit, scale in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6)):
        if n >= scale:
            return f"{n / scale:.3g} {unit}"
    return f"{n / 1e3:.3g} kB"

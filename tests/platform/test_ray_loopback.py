"""A local Ray started by urbanexp listens on loopback only (its ports accept code from whoever reaches them)."""

import ipaddress
import os
from pathlib import Path

import pytest

from urbanexp.platform.execution import ray_session


def _descendants(root: int) -> set[int]:
    children: dict[int, list[int]] = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        children.setdefault(int(fields[1]), []).append(int(stat.parent.name))
    found, todo = set(), [root]
    while todo:
        pid = todo.pop()
        found.add(pid)
        todo += children.get(pid, [])
    return found


def _listening_addresses(pids: set[int]) -> list[ipaddress.IPv4Address | ipaddress.IPv6Address]:
    """The local addresses of the TCP sockets in LISTEN state that these processes hold (from /proc)."""
    inodes = set()
    for pid in pids:
        for fd in Path(f"/proc/{pid}/fd").glob("*"):
            try:
                target = os.readlink(fd)
            except OSError:
                continue
            if target.startswith("socket:["):
                inodes.add(target[8:-1])
    addresses = []
    for table, size in (("/proc/net/tcp", 4), ("/proc/net/tcp6", 16)):
        for line in Path(table).read_text().splitlines()[1:]:
            cols = line.split()
            if cols[3] != "0A" or cols[9] not in inodes:  # 0A: LISTEN
                continue
            raw = bytes.fromhex(cols[1].split(":")[0])
            # /proc prints each 32-bit word of the address in host (little-endian) order
            packed = b"".join(raw[i : i + 4][::-1] for i in range(0, size, 4))
            address = ipaddress.ip_address(packed)
            addresses.append(getattr(address, "ipv4_mapped", None) or address)
    return addresses


@pytest.mark.skipif(not Path("/proc/net/tcp").exists(), reason="reads listening sockets from Linux's /proc")
def test_a_local_ray_listens_on_loopback_only():
    import ray

    with ray_session(None, num_cpus=1):
        ray.get(ray.remote(lambda: 1).remote())  # a worker process up too
        addresses = _listening_addresses(_descendants(os.getpid()))
    assert len(addresses) >= 3  # GCS, raylet, worker at least
    assert all(a.is_loopback for a in addresses), addresses

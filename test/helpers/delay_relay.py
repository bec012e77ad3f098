"""A delaying link between two network namespaces, in user space: this kernel has no netem.

Each namespace gets a TUN interface (an IP interface whose packets a process reads and writes)
with its host's address; this relay, started in the root namespace, attaches to both (``setns``
into each in turn, then ``TUNSETIFF``) and copies every IP packet from one to the other after a
fixed delay, in order. DDS sees an ordinary IPv4 link (multicast included: the TUN interfaces carry
``MULTICAST`` and a 224.0.0.0/4 route), every packet of it 50 ms late (``delay_ms``) each way.

Why not in the kernel: ``tc qdisc add ... netem`` (and ``fq``, needed to delay by a BPF-set
departure time) are "Specified qdisc kind is unknown" here; ``tbf`` only shapes the rate.

Run as root: ``python delay_relay.py NETNS_A TUN_A NETNS_B TUN_B DELAY_MS``; prints ``relay
up`` once attached, then runs until SIGINT/SIGTERM and prints the packets relayed each way.
"""

from __future__ import annotations

import ctypes
import fcntl
import heapq
import os
import select
import signal
import struct
import sys
import time
from dataclasses import dataclass, field

TUNSETIFF = 0x400454CA
IFF_TUN = 0x0001
IFF_NO_PI = 0x1000
CLONE_NEWNET = 0x40000000
MAX_PACKET = 65536


def _setns(path: str) -> None:
    libc = ctypes.CDLL(None, use_errno=True)
    fd = os.open(path, os.O_RDONLY)
    try:
        if libc.setns(fd, CLONE_NEWNET) != 0:
            err = ctypes.get_errno()
            raise OSError(err, f"setns {path}: {os.strerror(err)}")
    finally:
        os.close(fd)


def attach_tun(netns: str, name: str) -> int:
    """An fd on the TUN interface ``name`` of namespace ``netns`` (this thread returns home)."""
    home = "/proc/self/ns/net"
    home_fd = os.open(home, os.O_RDONLY)
    try:
        _setns(f"/run/netns/{netns}")
        fd = os.open("/dev/net/tun", os.O_RDWR)
        fcntl.ioctl(fd, TUNSETIFF, struct.pack("16sH", name.encode(), IFF_TUN | IFF_NO_PI))
    finally:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.setns(home_fd, CLONE_NEWNET)
        os.close(home_fd)
    os.set_blocking(fd, False)
    return fd


@dataclass(order=True)
class _Due:
    at_s: float
    seq: int
    out_fd: int = field(compare=False)
    packet: bytes = field(compare=False)


def relay(fd_a: int, fd_b: int, delay_s: float, stop: list[bool]) -> tuple[int, int]:
    """Copy packets a -> b and b -> a, each ``delay_s`` after it was read; packets relayed."""
    pending: list[_Due] = []
    seq = 0
    counts = {fd_a: 0, fd_b: 0}
    other = {fd_a: fd_b, fd_b: fd_a}
    while not stop[0]:
        now = time.monotonic()
        while pending and pending[0].at_s <= now:
            due = heapq.heappop(pending)
            try:
                os.write(due.out_fd, due.packet)
                counts[other[due.out_fd]] += 1
            except OSError:
                pass  # the far interface is down: the packet is lost, as on a wire
        timeout = max(0.0, pending[0].at_s - now) if pending else 0.2
        try:
            ready, _, _ = select.select([fd_a, fd_b], [], [], timeout)
        except InterruptedError:
            continue
        now = time.monotonic()
        for fd in ready:
            while True:
                try:
                    packet = os.read(fd, MAX_PACKET)
                except BlockingIOError:
                    break
                seq += 1
                heapq.heappush(pending, _Due(now + delay_s, seq, other[fd], packet))
    return counts[fd_a], counts[fd_b]


def main(argv: list[str]) -> int:
    if len(argv) != 5:
        print("usage: delay_relay.py NETNS_A TUN_A NETNS_B TUN_B DELAY_MS", file=sys.stderr)
        return 2
    ns_a, tun_a, ns_b, tun_b, delay_ms = argv
    fd_a, fd_b = attach_tun(ns_a, tun_a), attach_tun(ns_b, tun_b)
    stop = [False]

    def on_signal(_signum: int, _frame: object) -> None:
        stop[0] = True

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    print("relay up", flush=True)
    a_to_b, b_to_a = relay(fd_a, fd_b, float(delay_ms) * 1e-3, stop)
    print(f"relayed {a_to_b} packets {ns_a} -> {ns_b}, {b_to_a} back", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

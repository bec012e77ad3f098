"""Count DDS (RTPS) traffic on one interface, resends included: ``rtps_capture.py IFACE``.

Run inside a namespace on its end of the link (as root): a raw ``AF_PACKET`` socket sees every
IP packet on the wire in both directions, before the iptables rules of that host drop any. An
RTPS ``DATA`` or ``DATA_FRAG`` submessage is one sample (or fragment) of one writer, named by the
writer's GUID and a sequence number; the same one sent to the same destination (address and
port) again is a retransmission (a reliable writer repairing a loss; best-effort writers never
resend). Prints ``capture up``, then, at SIGINT/SIGTERM, one JSON line: packets, data
submessages, retransmissions, heartbeats and acknacks, per direction (``from <address>``).
"""

from __future__ import annotations

import json
import signal
import socket
import struct
import sys
from collections import Counter, defaultdict

ETH_P_ALL = 0x0003
DATA, DATA_FRAG, HEARTBEAT, ACKNACK = 0x15, 0x16, 0x07, 0x06


def parse(packet: bytes) -> tuple[str, str, list[tuple[int, bytes]]] | None:
    """(source address, destination "address:port", [(submessage id, key)]) of an RTPS packet."""
    if len(packet) < 28 or packet[0] >> 4 != 4 or packet[9] != 17:  # IPv4, UDP
        return None
    ihl = (packet[0] & 0x0F) * 4
    src, dst = socket.inet_ntoa(packet[12:16]), socket.inet_ntoa(packet[16:20])
    dport = struct.unpack_from("!H", packet, ihl + 2)[0]
    rtps = packet[ihl + 8 :]
    if len(rtps) < 20 or rtps[:4] != b"RTPS":
        return None
    prefix = rtps[8:20]
    out: list[tuple[int, bytes]] = []
    off = 20
    while off + 4 <= len(rtps):
        kind, flags = rtps[off], rtps[off + 1]
        endian = "<" if flags & 1 else ">"
        length = struct.unpack_from(endian + "H", rtps, off + 2)[0]
        body = rtps[off + 4 : off + 4 + length] if length else rtps[off + 4 :]
        if kind in (DATA, DATA_FRAG) and len(body) >= 20:
            key = prefix + body[8:20]  # writer GUID + sequence number
            if kind == DATA_FRAG and len(body) >= 24:
                key += body[20:24]  # fragment number
            out.append((kind, key))
        elif kind in (HEARTBEAT, ACKNACK):
            out.append((kind, b""))
        if not length:
            break
        off += 4 + length
    return src, f"{dst}:{dport}", out


def main(argv: list[str]) -> int:
    if len(argv) != 1:
        print("usage: rtps_capture.py IFACE", file=sys.stderr)
        return 2
    sock = socket.socket(socket.AF_PACKET, socket.SOCK_DGRAM, socket.htons(ETH_P_ALL))
    sock.bind((argv[0], 0))
    sock.settimeout(0.2)
    stop = [False]

    def on_signal(_signum: int, _frame: object) -> None:
        stop[0] = True

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    seen: set[tuple[str, bytes]] = set()
    counts: dict[str, Counter[str]] = defaultdict(Counter)
    print("capture up", flush=True)
    while not stop[0]:
        try:
            packet = sock.recv(65536)
        except (TimeoutError, InterruptedError):
            continue
        parsed = parse(packet)
        if parsed is None:
            continue
        src, dst, subs = parsed
        c = counts[f"from {src}"]
        c["packets"] += 1
        for kind, key in subs:
            if kind in (DATA, DATA_FRAG):
                c["data"] += 1
                if (dst, key) in seen:
                    c["retransmissions"] += 1
                seen.add((dst, key))
            else:
                c["heartbeats" if kind == HEARTBEAT else "acknacks"] += 1
    print(json.dumps({k: dict(v) for k, v in sorted(counts.items())}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

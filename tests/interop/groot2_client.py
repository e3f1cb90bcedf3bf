"""A Groot2 client written from BehaviorTree.CPP's groot2_protocol.h, for the tests and the bench."""

from __future__ import annotations

import random
import socket
import struct

import msgpack
import zmq

HEADER = struct.Struct("<BBI")  # protocol id, request type, request id
REPLY_HEADER_SIZE = HEADER.size + 16  # and the tree's 16-byte id


def free_port_pair() -> int:
    """A port P such that P and P+1 are free on 127.0.0.1."""
    for _ in range(100):
        port = random.randint(20000, 60000)
        try:
            with socket.socket() as a, socket.socket() as b:
                a.bind(("127.0.0.1", port))
                b.bind(("127.0.0.1", port + 1))
            return port
        except OSError:
            continue
    raise RuntimeError("no two free consecutive ports")


class Client:
    def __init__(self, port: int, timeout_ms: int = 3000):
        self.context = zmq.Context()
        self.socket = self.context.socket(zmq.REQ)
        self.socket.setsockopt(zmq.LINGER, 0)
        self.socket.setsockopt(zmq.RCVTIMEO, timeout_ms)
        self.socket.connect(f"tcp://127.0.0.1:{port}")

    def request(self, kind: bytes, *parts: bytes, header: bytes | None = None) -> list[bytes]:
        request_id = random.getrandbits(32)
        self.socket.send_multipart([header if header is not None else HEADER.pack(2, kind[0], request_id), *parts])
        reply = self.socket.recv_multipart()
        if reply[0] != b"error":
            protocol, echoed_kind, echoed_id = HEADER.unpack(reply[0][:HEADER.size])
            assert (protocol, bytes([echoed_kind]), echoed_id) == (2, kind, request_id)
            assert len(reply[0]) == REPLY_HEADER_SIZE
        return reply

    def full_tree(self) -> str:
        return self.request(b"T")[1].decode()

    def status(self) -> dict[int, int]:
        """uid -> status code, from the uid (uint16) + status (uint8) triples."""
        buffer = self.request(b"S")[1]
        return {uid: code for uid, code in struct.iter_unpack("<HB", buffer)}

    def blackboard(self, *names: str) -> dict:
        return msgpack.unpackb(self.request(b"B", ";".join(names).encode())[1])

    def close(self) -> None:
        self.socket.close(0)
        self.context.term()

"""The sandboxed worker process: reads runs from stdin, writes rows to its own pipe.

Started by ``benchmarks.batch.runner.Sandbox`` as ``python -m benchmarks.batch.worker``.
Messages are length-prefixed pickles. C-level output (OMPL, nanobind) is sent to stderr so
it can never corrupt the protocol, and the process leaves with ``os._exit`` so nanobind's
leak report at interpreter exit is not printed.

For the tests of the fault handling only, ``TENTACLE_BENCH_FAULT=crash:TEXT`` (or
``hang:TEXT``) makes the worker die (or sleep forever) on runs whose label contains TEXT.
"""

from __future__ import annotations

import logging
import os
import pickle
import signal
import socket
import struct
import sys
import time

_HEADER = struct.Struct("<Q")


def read_message(stream):
    """One message from a binary stream, or None at end of stream."""
    head = stream.read(_HEADER.size)
    if len(head) < _HEADER.size:
        return None
    (n,) = _HEADER.unpack(head)
    body = stream.read(n)
    if len(body) < n:
        return None
    return pickle.loads(body)


def write_message(stream, obj) -> None:
    body = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    stream.write(_HEADER.pack(len(body)) + body)
    stream.flush()


def _fault(label: str) -> None:
    spec = os.environ.get("TENTACLE_BENCH_FAULT", "")
    kind, _, text = spec.partition(":")
    if not text or text not in label:
        return
    if kind == "crash":
        os.kill(os.getpid(), signal.SIGSEGV)
    elif kind == "hang":
        time.sleep(10**6)


def main() -> None:
    out = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)  # anything printed (Python or C) lands on stderr, not in the protocol
    sys.stdout = sys.stderr
    logging.basicConfig(level=logging.ERROR, format="%(levelname)s %(name)s: %(message)s")
    from tentacle.benchmarks.batch.trial import execute

    worker = f"{socket.gethostname()}:{os.getpid()}"
    inp = sys.stdin.buffer
    write_message(out, ("ready", worker))
    while True:
        msg = read_message(inp)
        if msg is None or msg[0] == "stop":
            break
        _, run, scene_dict = msg
        _fault(run.label)
        write_message(out, ("row", execute(run, scene_dict, worker)))
    out.flush()
    sys.stderr.flush()
    os._exit(0)


if __name__ == "__main__":
    main()

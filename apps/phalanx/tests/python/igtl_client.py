"""OpenIGTLink clients for tests/stream.rs, on loopback, every wait bounded.

    igtl_client.py receive PORT SECONDS OUT.json
        pyigtl's OpenIGTLinkClient; every message it unpacks is kept (pyigtl itself
        keeps only the latest per device) until SECONDS pass or, once messages have
        come, none comes for 2 s (the stream ended). Writes [device, timestamp,
        [12 floats: R11 R21 R31 R12 R22 R32 R13 R23 R33 TX TY TZ]] per message.
    igtl_client.py stall PORT SECONDS OUT.json
        connects with a small receive buffer, never reads for SECONDS, then reports
        whether the server had dropped it (the connection closed under it), and closes.
    igtl_client.py blink PORT COUNT
        connects and disconnects COUNT times.
Prints "connected" once connected.
"""

import json
import socket
import sys
import time


class EveryMessage(dict):
    """pyigtl stores each unpacked message as incoming_messages[device] = message."""

    def __init__(self):
        super().__init__()
        self.log = []

    def __setitem__(self, device, message):
        self.log.append(message)
        super().__setitem__(device, message)


def receive(port, seconds, out):
    import pyigtl

    client = pyigtl.OpenIGTLinkClient(host="127.0.0.1", port=port, start_now=False)
    every = EveryMessage()
    client.incoming_messages = every
    client.start()
    start = time.time()
    while not client.is_connected() and time.time() - start < 10:
        time.sleep(0.01)
    if not client.is_connected():
        sys.exit("not connected")
    print("connected", flush=True)
    last_count, last_change = 0, time.time()
    while time.time() - start < seconds:
        time.sleep(0.05)
        with client.lock_incoming_messages:
            n = len(every.log)
        if n != last_count:
            last_count, last_change = n, time.time()
        elif n > 0 and time.time() - last_change > 2.0:
            break
    client.stop()
    rows = []
    for m in every.log:
        if m.message_type != "TRANSFORM":
            continue
        x = m.matrix
        values = [float(x[r, c]) for c in range(3) for r in range(3)] + [float(x[r, 3]) for r in range(3)]
        rows.append([m.device_name, m.timestamp, values])
    with open(out, "w") as f:
        json.dump(rows, f)


def stall(port, seconds, out):
    s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    s.connect(("127.0.0.1", port))
    print("connected", flush=True)
    time.sleep(seconds)
    # Drain what is buffered: a dropped client then sees the end of the stream.
    s.settimeout(0.2)
    dropped, received = False, 0
    deadline = time.time() + 5
    while time.time() < deadline:
        try:
            chunk = s.recv(1 << 20)
        except socket.timeout:
            break
        except ConnectionResetError:
            dropped = True
            break
        if not chunk:
            dropped = True
            break
        received += len(chunk)
    s.close()
    with open(out, "w") as f:
        json.dump({"dropped": dropped, "bytes_after_stall": received}, f)


def blink(port, count):
    for _ in range(count):
        s = socket.create_connection(("127.0.0.1", port), timeout=5)
        s.close()
        time.sleep(0.05)
    print("connected", flush=True)


if __name__ == "__main__":
    mode, port = sys.argv[1], int(sys.argv[2])
    if mode == "receive":
        receive(port, float(sys.argv[3]), sys.argv[4])
    elif mode == "stall":
        stall(port, float(sys.argv[3]), sys.argv[4])
    else:
        blink(port, int(sys.argv[3]))

"""A stand-in for the ardusub / ardurover binaries, for the launcher's and session's tests."""

from __future__ import annotations

import json
import socket
import stat
import sys
from pathlib import Path

# A stand-in for ardusub / ardurover: records its argv, listens on --base-port like serial0,
# and with --model JSON plays SITL's side of the JSON interface (servo packet, wait for the
# sensor reply, next frame). It stops on SIGTERM, and by itself after 30 s whatever happens.
_FAKE_SITL = r'''#!{python}
import json, signal, socket, struct, sys, time
MODE = "{mode}"
argv = sys.argv[1:]
with open("argv.json", "w") as f:
    json.dump(argv, f)
def opt(name, default=""):
    return argv[argv.index(name) + 1] if name in argv else default
print("fake SITL", MODE, " ".join(argv), flush=True)
if MODE == "crash":
    print("Vehicle model not found", flush=True)
    sys.exit(3)
stop = False
def on_term(*_):
    global stop
    stop = True
signal.signal(signal.SIGTERM, signal.SIG_IGN if MODE == "stubborn" else on_term)
serial0 = socket.socket()
serial0.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
serial0.bind(("127.0.0.1", int(opt("--base-port"))))
serial0.listen(8)
physics = None
if opt("--model").upper().startswith("JSON"):
    physics = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    physics.settimeout(0.2)
    target = ("127.0.0.1", int(opt("--sim-port-out")))
frame, replies = 0, 0
started = time.monotonic()
while not stop and time.monotonic() - started < 30.0:
    if MODE == "exit_soon" and time.monotonic() - started > 2.0:
        print("fake SITL giving up", flush=True)
        sys.exit(5)
    if physics is not None:
        physics.sendto(struct.pack("<HHI16H", 18458, 400, frame, *([1500] * 16)), target)
        try:
            data = physics.recv(4096)
        except (socket.timeout, ConnectionRefusedError):
            continue
        if data.startswith(b"\n{{") and b'"timestamp"' in data:
            frame += 1
            replies += 1
            with open("replies.txt", "w") as f:
                f.write(str(replies))
    time.sleep(0.005)
sys.exit(0)
'''


def fake_sitl_dir(root: Path, mode: str = "serve", sub: str = "") -> Path:
    """A folder (``root`` or ``root/sub``) with fake ardusub and ardurover; ``mode``: serve, crash,
    stubborn (ignores SIGTERM) or exit_soon (exits with 5 after 2 s)."""
    folder = root / sub if sub else root
    folder.mkdir(parents=True, exist_ok=True)
    for name in ("ardusub", "ardurover"):
        path = folder / name
        path.write_text(_FAKE_SITL.format(python=sys.executable, mode=mode))
        path.chmod(path.stat().st_mode | stat.S_IXUSR)
    return root


def bindable(port: int, kind: int) -> bool:
    """Whether 127.0.0.1:``port`` can be bound now (``kind``: SOCK_STREAM or SOCK_DGRAM)."""
    with socket.socket(socket.AF_INET, kind) as sock:
        try:
            sock.bind(("127.0.0.1", port))
        except OSError:
            return False
        return True


def argv_of(workdir: Path) -> list[str]:
    """The command line a fake binary was started with (it records it in its working folder)."""
    return json.loads((workdir / "argv.json").read_text())


def flag_value(argv: list[str], flag: str) -> str:
    """The value after ``flag`` in ``argv``."""
    return argv[argv.index(flag) + 1]

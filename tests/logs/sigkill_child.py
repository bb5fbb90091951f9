"""A process that records until it is killed (used by test_sigkill.py).

Usage: python sigkill_child.py OUT.mcap. Writes a plan, then a SIM_STATE frame and a
state snapshot with a sequence number every ~2 ms, printing "SEQ LOG_TIME_NS" after
every 20th so that the test knows how far it got.
"""

from __future__ import annotations

import sys
import time

from pymavlink.dialects.v20 import ardupilotmega as mavlink2
from run_samples import planned

from logs.recorder import RunRecorder


def main() -> None:
    rec = RunRecorder.open(sys.argv[1], {"scenario": "sigkill"})
    rec.write_plan(planned("open"), time.time_ns())
    mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    seq = 0
    while True:
        now = time.time_ns()
        msg = mavlink2.MAVLink_sim_state_message(1, 0, 0, 0, 0, 0, 0, 0, 0, -9.8, 0, 0, 0, 56.55, 2.25, -1.0, 0, 0, 0, 0, 0, 565500000, 22500000)
        rec.write_mavlink("auv", "rx", bytes(msg.pack(mav)), now)
        rec.write_state({"seq": seq, "state": "running"}, now)
        if seq % 20 == 0:
            print(seq, now, flush=True)
        seq += 1
        time.sleep(0.002)


if __name__ == "__main__":
    main()

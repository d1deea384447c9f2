"""The PX4 link over a serial port (a Pixhawk's TELEM2), on a real pty pair.  On the far end a
small thread plays the autopilot's UART: heartbeats at 5 Hz, COMMAND_ACK for each command."""

from __future__ import annotations

import os
import select
import threading
import tty

import pytest
from pymavlink.dialects.v20 import common as mav

from fleet.px4 import CommandRejected, Px4Link, modes
from tests.conftest import wait_for



class UartAutopilot(threading.Thread):
    def __init__(self, fd: int, result: int) -> None:
        super().__init__(daemon=True)
        self.fd, self.result = fd, result
        self.enc = mav.MAVLink(None, srcSystem=1, srcComponent=1)
        self.dec = mav.MAVLink(None)
        self.seen: list = []
        self.stop = threading.Event()

    def run(self) -> None:
        hb = mav.MAVLink_heartbeat_message(mav.MAV_TYPE_QUADROTOR, mav.MAV_AUTOPILOT_PX4,
                                           mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                                           modes.encode(modes.HOLD), mav.MAV_STATE_STANDBY, 3)
        while not self.stop.is_set():
            os.write(self.fd, hb.pack(self.enc))
            r, _, _ = select.select([self.fd], [], [], 0.2)
            if not r:
                continue
            for m in self.dec.parse_buffer(os.read(self.fd, 4096)) or []:
                self.seen.append(m)
                if m.get_type() == "COMMAND_LONG":
                    ack = mav.MAVLink_command_ack_message(m.command, self.result, 0, 0,
                                                          m.get_srcSystem(), m.get_srcComponent())
                    os.write(self.fd, ack.pack(self.enc))


@pytest.mark.parametrize("result", [mav.MAV_RESULT_ACCEPTED, mav.MAV_RESULT_DENIED])
def test_link_over_a_serial_port(result):
    master, slave = os.openpty()
    tty.setraw(slave)
    px4 = UartAutopilot(master, result)
    px4.start()
    link = Px4Link.over_serial(os.ttyname(slave), 921600)
    try:
        link.wait_heartbeat(3)
        assert link.telemetry().mode == modes.HOLD
        if result == mav.MAV_RESULT_ACCEPTED:
            link.arm()
        else:
            with pytest.raises(CommandRejected, match="^MAV_CMD_COMPONENT_ARM_DISARM rejected: "
                                                      r"DENIED \(while arming\)$"):
                link.arm()
        [cmd] = [m for m in px4.seen if m.get_type() == "COMMAND_LONG"]
        assert (cmd.command, cmd.param1, cmd.get_srcComponent()) == (
            mav.MAV_CMD_COMPONENT_ARM_DISARM, 1.0, mav.MAV_COMP_ID_ONBOARD_COMPUTER)
        wait_for(lambda: any(m.get_type() == "HEARTBEAT" for m in px4.seen), 2.5,
                 "the companion's heartbeat on the UART")
    finally:
        link.close()
        px4.stop.set()
        px4.join(2.0)
        os.close(master)
        os.close(slave)

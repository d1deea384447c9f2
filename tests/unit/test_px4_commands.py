"""COMMAND_LONG / COMMAND_ACK: register, send, wait, resend, and the error texts."""

from __future__ import annotations

import threading

import pytest
from pymavlink.dialects.v20 import common as mav

from fleet.px4.commands import CommandTable
from fleet.px4.errors import CommandRejected, CommandTimeout


def _ack(command: int, result: int):
    return mav.MAVLink_command_ack_message(command, result)


def test_ack_after_a_lost_first_try_is_a_retry_with_confirmation():
    table = CommandTable()
    sent = []

    def send(msg):
        sent.append(msg.confirmation)
        if len(sent) == 2:  # the first one was lost
            table.on_ack(_ack(msg.command, mav.MAV_RESULT_ACCEPTED))

    table.run(send, 1, mav.MAV_CMD_COMPONENT_ARM_DISARM, (1,), "arming", timeout_s=0.05)
    assert sent == [0, 1] and table.stats["retries"] == 1


def test_refusal_names_command_result_and_what_we_were_doing():
    table = CommandTable()
    send = lambda msg: table.on_ack(_ack(msg.command, mav.MAV_RESULT_TEMPORARILY_REJECTED))
    with pytest.raises(CommandRejected) as err:
        table.run(send, 1, mav.MAV_CMD_DO_SET_MODE, (1, 6), "starting offboard")
    assert str(err.value) == ("MAV_CMD_DO_SET_MODE rejected: TEMPORARILY_REJECTED "
                              "(while starting offboard)")


def test_silence_is_a_timeout_after_every_attempt():
    table = CommandTable()
    sent = []
    with pytest.raises(CommandTimeout, match=r"MAV_CMD_NAV_LAND: no COMMAND_ACK after 3 "
                                             r"attempts of 0.02 s \(while landing\)"):
        table.run(sent.append, 1, mav.MAV_CMD_NAV_LAND, (), "landing", timeout_s=0.02)
    assert len(sent) == 3


def test_in_progress_keeps_waiting_and_stray_acks_are_counted():
    table = CommandTable()
    table.on_ack(_ack(mav.MAV_CMD_NAV_LAND, mav.MAV_RESULT_ACCEPTED))
    assert table.stats["stray_acks"] == 1

    def send(msg):
        table.on_ack(_ack(msg.command, mav.MAV_RESULT_IN_PROGRESS))
        threading.Timer(0.03, table.on_ack,
                        (_ack(msg.command, mav.MAV_RESULT_ACCEPTED),)).start()

    table.run(send, 1, mav.MAV_CMD_NAV_TAKEOFF, (), "taking off", timeout_s=0.5)
    assert table.stats["retries"] == 0

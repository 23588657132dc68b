"""python-canopen, an independent CANopen master, drives an emulated drive.

The drive runs in real time on a python-can `virtual` bus (hostsim/realtime/loop.py);
python-canopen's BaseNode402, configured from our EDS, reads the PDO configuration by
SDO, selects cyclic synchronous torque, takes the drive to OPERATION ENABLED through the
CiA 402 state machine and commands a torque.
"""

import time
import uuid

import can
import canopen
import numpy as np
import pytest
from repo_paths import EDS

from hostsim.drive.node import Cia402Drive, DriveConfig
from hostsim.plant.independent import IndependentRodPlant
from hostsim.realtime import RealtimeNodeRunner


@pytest.fixture
def drive_and_master():
    channel = "exohil-" + uuid.uuid4().hex
    plant = IndependentRodPlant()
    # wall-clock pacing on a shared 2-core machine: give the drive's watchdogs room for
    # scheduling hiccups of the Python threads (the RPDO deadline and SYNC loss are
    # tested in lockstep, tests/hostsim/test_drive_cia402.py)
    config = DriveConfig(sync_timeout_cycles=100, od_overrides={(0x1400, 5): 200})
    drive = Cia402Drive(1, 0, plant, np.random.default_rng(0), config)
    drive_bus = can.Bus(interface="virtual", channel=channel)
    network = canopen.Network()
    network.connect(interface="virtual", channel=channel)
    node = canopen.BaseNode402(1, str(EDS))
    network.add_node(node)
    runner = RealtimeNodeRunner(drive_bus, [drive])
    try:
        runner.start()
        node.nmt.wait_for_heartbeat(timeout=2.0)
        yield drive, plant, node, network
    finally:
        network.sync.stop()
        network.disconnect()
        runner.stop()
        drive_bus.shutdown()


@pytest.mark.timeout(60)
def test_base_node_402_enables_the_drive_in_cst_and_commands_torque(drive_and_master):
    drive, plant, node, network = drive_and_master
    assert node.sdo[0x1000].raw == 0x00020192
    node.setup_402_state_machine()
    node.op_mode = "CYCLIC SYNCHRONOUS TORQUE"
    assert node.op_mode == "CYCLIC SYNCHRONOUS TORQUE"
    node.nmt.state = "OPERATIONAL"
    network.sync.start(0.002)
    node.rpdo[1].start(0.002)  # the drive watches the RPDO deadline (0x1400 sub 5)
    node.state = "OPERATION ENABLED"
    assert node.state == "OPERATION ENABLED"
    assert drive.cia402_state == 4

    x0 = plant.rod_length_m(0)
    node.rpdo[1]["Target torque"].raw = 300  # per mille of rated torque
    deadline = time.monotonic() + 5.0
    while time.monotonic() < deadline and plant.rod_length_m(0) - x0 < 1e-3:
        time.sleep(0.01)
    assert plant.rod_length_m(0) - x0 >= 1e-3  # the rod extends under positive torque
    node.tpdo[2].wait_for_reception(timeout=1.0)
    assert node.tpdo[2]["Torque actual value"].raw > 200

    node.state = "SWITCH ON DISABLED"
    assert drive.cia402_state == 1

"""python-canopen as an independent master of the emulated drives, in another process.

`exohil node drives` runs the four drives and the plant in real time on exohil hub;
python-canopen joins the hub with python-can's socketcand interface, reads drive 2's
identity (0x1018) by SDO and walks its CiA 402 state machine to OPERATION ENABLED, checking
the statusword (0x6041) by SDO at every step. The drive takes its controlword by RPDO only
(an SDO write of 0x6040 is refused), so python-canopen's BaseNode402 sends each command in
RPDO1 with SYNC from python-canopen.
"""

import signal

import canopen
import pytest
from repo_paths import EDS
from rt_helpers import exohil, last_json

from hostsim.hub import SocketcandHub
from protocol import cia402, contract

WALK = (
    ("READY TO SWITCH ON", cia402.READY_TO_SWITCH_ON),
    ("SWITCHED ON", cia402.SWITCHED_ON),
    ("OPERATION ENABLED", cia402.OPERATION_ENABLED),
)


@pytest.mark.timeout(180)
def test_python_canopen_reads_the_identity_and_enables_drive_2_over_the_hub(children):
    with SocketcandHub(port=0) as hub:
        drives = exohil(
            "node",
            "drives",
            "--json",
            "--sync-timeout-cycles",
            "100",
            "-i",
            "socketcand",
            "-c",
            "exohil",
            "--bus-kwargs",
            "host=127.0.0.1",
            "port=%d" % hub.port,
        )
        children.append(drives)
        network = canopen.Network()
        network.connect(
            interface="socketcand",
            channel="exohil",
            host="127.0.0.1",
            port=hub.port,
            tcp_tune=True,
        )
        try:
            node = canopen.BaseNode402(2, str(EDS))
            network.add_node(node)
            # a loaded host answers late: python-canopen's own timeouts are for a real bus
            node.sdo.RESPONSE_TIMEOUT = 3.0
            node.TIMEOUT_SWITCH_STATE_FINAL = 10.0
            node.TIMEOUT_SWITCH_STATE_SINGLE = 5.0
            node.TIMEOUT_CHECK_TPDO = 5.0
            node.nmt.wait_for_heartbeat(timeout=60.0)
            assert node.sdo[0x1000].raw == contract.DEVICE_TYPE_CIA402_SERVO
            identity = node.sdo[0x1018]
            vendor, product = contract.EMULATED_DRIVE_IDENTITY
            assert (identity[1].raw, identity[2].raw) == (vendor, product)
            node.sdo[0x1400][5].raw = 500  # RPDO deadline (its maximum, ms): python-canopen jitters
            node.setup_402_state_machine()
            node.op_mode = "CYCLIC SYNCHRONOUS TORQUE"
            node.nmt.state = "OPERATIONAL"
            network.sync.start(0.002)
            node.rpdo[1].start(0.002)
            for name, state in WALK:
                node.state = name
                assert cia402.state_from_statusword(node.sdo[0x6041].raw) == state, name
            node.state = "SWITCH ON DISABLED"
            assert cia402.state_from_statusword(node.sdo[0x6041].raw) == cia402.SWITCH_ON_DISABLED
        finally:
            network.sync.stop()
            network.disconnect()
            drives.send_signal(signal.SIGTERM)
            out, err = drives.communicate(timeout=60)
    result = last_json(out)
    enabled = [d["node_id"] for d in result["drives"] if d["was_enabled"]]
    assert enabled == [2], err  # only the drive python-canopen enabled

"""NMT rules (CiA 301): boot-up first, heartbeat states that follow the commands, services
only in the states that allow them.

A drive's NMT state is what the trace has shown: PRE-OPERATIONAL after its boot-up, then
what each NMT command to it (or to all nodes) leads to; a reset command makes it boot again.
Times in microseconds.
"""

from hostsim.check import context as ctx
from protocol import nmt

_AFTER_COMMAND = {
    nmt.CMD_START: nmt.STATE_OPERATIONAL,
    nmt.CMD_STOP: nmt.STATE_STOPPED,
    nmt.CMD_ENTER_PRE_OPERATIONAL: nmt.STATE_PRE_OPERATIONAL,
    nmt.CMD_RESET_NODE: nmt.STATE_BOOTUP,
    nmt.CMD_RESET_COMMUNICATION: nmt.STATE_BOOTUP,
}


class NmtRules:
    def __init__(self, findings: ctx.Findings, network: ctx.Network):
        self.f = findings
        self.net = network
        # node -> (time of the last command, state before it): a heartbeat already on its
        # way may still show the old state within one cycle of the command
        self.changed = {}
        self.start_listeners = []  # called (t, drive) when a command starts a drive

    def command(self, t, command, node_id):
        targets = self.net.drives.values() if node_id == 0 else ()
        if node_id in self.net.drives:
            targets = (self.net.drives[node_id],)
        state = _AFTER_COMMAND.get(command)
        if state is None:
            return
        for drive in targets:
            self.changed[drive.node_id] = (t, drive.nmt_state)
            if state == nmt.STATE_BOOTUP:
                drive.booted = False
                drive.nmt_state = None
                continue
            if state == nmt.STATE_OPERATIONAL and drive.nmt_state != state:
                for listener in self.start_listeners:
                    listener(t, drive)
            drive.nmt_state = state

    def drive_frame(self, t, can_id, drive: ctx.Drive) -> None:
        """Any frame a drive sends but its boot-up."""
        self.f.check("NMT-BOOT")
        if not drive.booted:
            self.f.violate(
                t,
                "NMT-BOOT",
                can_id,
                f"boot-up 0x{0x700 + drive.node_id:03X}#00 before any other frame of drive "
                f"{drive.node_id}",
                "a frame before it",
            )
            drive.booted = True  # once per boot
            if drive.nmt_state is None:
                drive.nmt_state = nmt.STATE_PRE_OPERATIONAL

    def heartbeat(self, t, can_id, drive: ctx.Drive, state: int) -> None:
        if state == nmt.STATE_BOOTUP:
            drive.booted = True
            drive.nmt_state = nmt.STATE_PRE_OPERATIONAL
            self.changed.pop(drive.node_id, None)
            return
        self.drive_frame(t, can_id, drive)
        self.f.check("NMT-STATE")
        if state == drive.nmt_state:
            return
        since = self.changed.get(drive.node_id)
        if since is not None and t - since[0] <= self.net.cycle_us and state == since[1]:
            return
        expected = drive.nmt_state
        self.f.violate(
            t,
            "NMT-STATE",
            can_id,
            "heartbeat state %s, as the NMT commands so far"
            % (nmt.STATE_NAMES.get(expected, "unknown") if expected is not None else "unknown"),
            nmt.STATE_NAMES.get(state, f"0x{state:02X}"),
        )
        drive.nmt_state = state  # follow the drive, so one wrong state is one violation

    def pdo(self, t, can_id, drive: ctx.Drive, what: str) -> None:
        self.f.check("NMT-SERVICE")
        if drive.nmt_state != nmt.STATE_OPERATIONAL:
            self.f.violate(
                t,
                "NMT-SERVICE",
                can_id,
                f"{what} only while drive {drive.node_id} is OPERATIONAL",
                "drive %s" % nmt.STATE_NAMES.get(drive.nmt_state, "not booted"),
            )

    def sdo(self, t, can_id, drive: ctx.Drive) -> None:
        self.f.check("NMT-SERVICE")
        if drive.nmt_state == nmt.STATE_STOPPED:
            self.f.violate(
                t,
                "NMT-SERVICE",
                can_id,
                f"no SDO while drive {drive.node_id} is STOPPED",
                "an SDO frame",
            )

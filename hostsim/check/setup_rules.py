"""CTRL-SETUP: the controller ran protocol/contract.py's set-up on a drive before starting it.

The expected steps are contract.sdo_setup itself, built with what this controller chose and
the trace shows: the heartbeat it wrote to 0x1017, the cycle it wrote to 0x1006, the torque
limit it wrote to 0x6072 and the identity it read from 0x1018 (any vendor's drive may be
used; the controller must check the identity it was given). Each step must appear, in order,
among the SDO transfers the drive completed since its boot-up: an upload whose value meets
the step's mask, a download of the step's value, neither aborted. Transfers are kept per
drive up to MAX_TRANSFERS (a set-up list is a dozen), so memory stays bounded.
"""

from hostsim.check import context as ctx
from protocol import contract, objects

MAX_TRANSFERS = 256


class SetupRules:
    def __init__(self, findings: ctx.Findings, network: ctx.Network):
        self.f = findings
        self.net = network
        self.transfers = {n: [] for n in network.drives}

    def booted(self, node_id):
        self.transfers[node_id] = []

    def transfer(self, _t, node_id, kind, index, subindex, value, abort_code):
        done = self.transfers[node_id]
        if len(done) < MAX_TRANSFERS:
            done.append((kind, index, subindex, int.from_bytes(value, "little"), abort_code))

    def _chosen(self, done, index, subindex, default):
        value = default
        for _kind, i, s, v, abort in done:
            if (i, s) == (index, subindex) and not abort:
                value = v
        return value

    def started(self, t, drive: ctx.Drive):
        done = self.transfers[drive.node_id]
        steps = contract.sdo_setup(
            self.net.controller_id,
            self._chosen(done, 0x1017, 0, contract.HEARTBEAT_PERIOD_MS),
            self._chosen(done, 0x1006, 0, objects.entry(0x1006).default),
            self._chosen(done, 0x6072, 0, objects.entry(0x6072).default),
            identity=(
                self._chosen(done, 0x1018, 1, contract.EMULATED_DRIVE_IDENTITY[0]),
                self._chosen(done, 0x1018, 2, contract.EMULATED_DRIVE_IDENTITY[1]),
            ),
        )
        self.f.check("CTRL-SETUP")
        at = 0
        for index, subindex, value, mask, _size in steps:
            kind = "upload" if mask else "download"
            while at < len(done):
                k, i, s, v, abort = done[at]
                at += 1
                if (k, i, s) != (kind, index, subindex) or abort:
                    continue
                if (v & mask == value) if mask else v == value:
                    break
            else:
                if mask:
                    want = (
                        f"an upload of 0x{index:04X}:{subindex} reading 0x{value:X} "
                        f"(mask 0x{mask:X})"
                    )
                else:
                    want = f"a download of 0x{value:X} to 0x{index:04X}:{subindex}"
                self.f.violate(
                    t,
                    "CTRL-SETUP",
                    0x000,
                    f"before NMT start of drive {drive.node_id}: {want}, after the steps "
                    "before it (protocol/contract.py)",
                    "missing, aborted or another value",
                )
                return

"""What became of each injected fault: detection, safe state, overtravel and force after it.

`Outcome` follows one FaultSpec through a run (hostsim/faults/injector.py feeds it):
- injection: `t_inject_us`, when the fault took effect (None: the run ended before it),
  and the plant's truth record at that instant (each rod's length extremes and peak force);
- detection: the first EMCY on the bus at or after the injection with a code other than
  0x0000: the controller's (COB-ID 0x080 + its node id; `detected_by` is "controller: "
  and the stop reason its telemetry gives at that instant, `stop_category` its
  telemetry's "stop_category", None while the firmware has none) or a drive's (its own
  watchdog: "drive N: " and the code's name, stop_category None);
- the plant, sampled every SAMPLE_US from the injection on: `safe` when every rod is at
  rest (|rod speed| < REST_SPEED_M_S, 1 mm/s) and no drive produces motion (power stage
  off, or braking/holding with its speed ramp at zero); `t_safe_us` is the first sample
  at or after the detection from which every sample to the end of the run is safe;
  `max_overtravel_mm`, how far a rod went beyond the controller's hard stroke
  (supervisor hard_min_inc..hard_max_inc, 167..333 mm by default), and `max_force_N`, the
  largest |rod force| (load-cell truth, a push included). Where the plant's own extremes
  (updated every sub-step) grew after the injection, they are exact and used; else the
  1 ms samples are.

Units in `as_dict` (the JSON `injected` objects): s, mm, N; EMCY codes as sent.
"""

SAMPLE_US = 1000
REST_SPEED_M_S = 1e-3


class Outcome:
    def __init__(self, spec):
        self.spec = spec
        self.t_inject_us: int | None = None
        self.t_detect_us: int | None = None
        self.detected_by: str | None = None
        self.code: int | None = None
        self.stop_category = None
        self.safe_since_us: int | None = None
        self.max_overtravel_mm = 0.0
        self.max_force_N = 0.0
        self.truth_at_inject: list[dict] | None = None

    def injected(self, now_us: int, truths: list[dict]) -> None:
        self.t_inject_us = now_us
        self.truth_at_inject = truths

    def detect(self, now_us: int, by: str, code: int, stop_category) -> None:
        self.t_detect_us = now_us
        self.detected_by = by
        self.code = code
        self.stop_category = stop_category

    def sample(self, now_us: int, safe: bool, overtravel_mm: float, force_N: float) -> None:
        if overtravel_mm > self.max_overtravel_mm:
            self.max_overtravel_mm = overtravel_mm
        if force_N > self.max_force_N:
            self.max_force_N = force_N
        if self.t_detect_us is None or now_us < self.t_detect_us:
            return
        if not safe:
            self.safe_since_us = None
        elif self.safe_since_us is None:
            self.safe_since_us = now_us

    def finish(self, truths: list[dict], hard_min_mm: float, hard_max_mm: float) -> None:
        """Fold in the plant's exact extremes where they moved after the injection."""
        if self.truth_at_inject is None:
            return
        for before, now in zip(self.truth_at_inject, truths, strict=True):
            if now["max_length_mm"] > before["max_length_mm"]:
                self.max_overtravel_mm = max(
                    self.max_overtravel_mm, now["max_length_mm"] - hard_max_mm
                )
            if now["min_length_mm"] < before["min_length_mm"]:
                self.max_overtravel_mm = max(
                    self.max_overtravel_mm, hard_min_mm - now["min_length_mm"]
                )
            if now["peak_force_N"] > before["peak_force_N"]:
                self.max_force_N = max(self.max_force_N, now["peak_force_N"])

    def as_dict(self) -> dict:
        def s(t_us):
            return None if t_us is None else t_us / 1e6

        return {
            "spec": self.spec.text,
            "t_inject_s": s(self.t_inject_us),
            "detected": self.t_detect_us is not None,
            "t_detect_s": s(self.t_detect_us),
            "detected_by": self.detected_by,
            "code": self.code,
            "stop_category": self.stop_category,
            "t_safe_s": s(self.safe_since_us),
            "max_overtravel_mm": self.max_overtravel_mm if self.t_inject_us is not None else None,
            "max_force_N": self.max_force_N if self.t_inject_us is not None else None,
        }

"""How many examples the system-level safety properties draw (each is a lockstep run of a
second or more, so far fewer than the unit properties' 200).

ci and dev: SYSTEM_EXAMPLES (8) per property; deep: 400; EXOHIL_SAFETY_EXAMPLES overrides both
(a local campaign: EXOHIL_SAFETY_EXAMPLES=1000 pytest tests/system/test_safety_*.py).
"""

import os

_PROFILE = os.environ.get("HYPOTHESIS_PROFILE", "ci" if os.environ.get("CI") else "dev")
SYSTEM_EXAMPLES = int(
    os.environ.get("EXOHIL_SAFETY_EXAMPLES", "400" if _PROFILE == "deep" else "8")
)
STATEFUL_EXAMPLES = max(2, SYSTEM_EXAMPLES // 2)

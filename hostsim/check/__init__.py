"""`exohil check`: a CAN trace checked against the exohil contract (protocol/), rule by rule.

rules.py is the table of rules (id, family, meaning, source); trace.py reads a trace with
python-can's readers; engine.py streams it through the rule families (frames, nmt_rules,
sdo_rules, timing, cia402_rules, setup_rules) and returns a Result; report.py prints it as
text, JSON or Markdown. replay.py is `exohil replay`: one side of a trace against our
emulation of the other. docs/check.md is the user's page.
"""

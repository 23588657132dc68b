"""docs/check.md's rule table is the one hostsim/check/rules.py generates, rule for rule."""

from repo_paths import ROOT

from hostsim.check.rules import RULES, rule_table_markdown, with_rule_table

PAGE = ROOT / "docs" / "check.md"


def test_the_page_holds_the_generated_rule_table():
    page = PAGE.read_text(encoding="utf-8")
    assert with_rule_table(page) == page, (
        "docs/check.md is stale: python3 -m hostsim.check.rules docs/check.md"
    )
    assert rule_table_markdown() in page


def test_every_rule_has_a_unique_id_a_source_and_one_line():
    ids = [r.id for r in RULES]
    assert len(ids) == len(set(ids))
    for rule in RULES:
        assert rule.source in ("CiA 301", "CiA 402", "protocol", "trace")
        assert rule.side in ("drive", "controller", "both", "trace")
        assert "\n" not in rule.description and "|" not in rule.description

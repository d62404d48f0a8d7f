"""Claims that an optional dependency leaves out are named, with the reason, never dropped
silently: the registry's ``unavailable_claims`` and the footer of ``list`` and ``run``."""

import importlib

import checks.audit.adapters as adapters
import checks.claims.audit as audit_claims
import checks.registry as registry
from checks.cli import main


def test_a_missing_library_leaves_its_claims_out_and_named(monkeypatch):
    reasons = {name: None for name in adapters.ADAPTERS}
    reasons["quantecon.vi"] = "needs quantecon: pip install 'theorem-check[audit]'"
    monkeypatch.setattr(adapters, "available_adapters", lambda: reasons)
    try:
        module = importlib.reload(audit_claims)
        ids = {c.id for c in module.CLAIMS}
        assert "value-within-promise@quantecon.vi" not in ids
        assert "value-within-promise@quantecon.pi" in ids
        assert module.UNAVAILABLE == {
            "value-within-promise@quantecon.vi": reasons["quantecon.vi"],
            "policy-within-promise@quantecon.vi": reasons["quantecon.vi"],
        }
    finally:
        monkeypatch.undo()
        importlib.reload(audit_claims)


def test_list_names_the_claims_it_cannot_run(monkeypatch, capsys):
    registry.all_claims()
    monkeypatch.setitem(registry._unavailable, "value-within-promise@x.y", "needs x: pip install x")
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    assert "not run here (1 claims need an optional dependency):" in out
    assert "  value-within-promise@x.y: needs x: pip install x" in out

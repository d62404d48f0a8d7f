"""The claims' catalogue: what ``theorem-check list`` and ``show`` print, without importing the
claim modules (which load scipy, CVXPY and CasADi: about 1.5 s) when nothing changed.

The catalogue is built from the registry and cached as JSON in the user's cache directory
(``$XDG_CACHE_HOME/theorem-check`` or ``~/.cache/theorem-check``), under a key that hashes the
version and every source file of ``checks``, ``solvers`` and ``theory`` (and the
bibliography): an edit anywhere rebuilds it, so it is never stale. A cache that cannot be
written (a read-only home) only costs the import.
"""

from __future__ import annotations

import hashlib
import json
import os
import pathlib
import tempfile

from checks import __version__ as VERSION

__all__ = ["catalogue", "entry"]

_PACKAGES = ("checks", "solvers", "theory")
_SUFFIXES = (".py", ".bib", ".j2")


def _source_key():
    from checks.bibliography import _path as bibliography_path

    root = pathlib.Path(__file__).resolve().parents[1]
    digest = hashlib.sha256(VERSION.encode())
    for package in _PACKAGES:
        for path in sorted((root / package).rglob("*")):
            if path.suffix in _SUFFIXES and path.is_file():
                digest.update(str(path.relative_to(root)).encode())
                digest.update(path.read_bytes())
    bib = bibliography_path()  # paper/references.bib in a checkout, outside the packages
    if bib.is_file():
        digest.update(bib.read_bytes())
    return digest.hexdigest()[:20]


def _cache_dir():
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return pathlib.Path(base) / "theorem-check"


def _describe(c):
    from checks.bibliography import format_entry

    return {
        "id": c.id,
        "title": c.title,
        "expect": c.expect,
        "family": c.family,
        "statement": c.statement,
        "source": c.source,
        "references": {key: format_entry(key) for key in c.references},
        "hypotheses": c.hypotheses,
        "errata": c.errata,
        "margin_units": c.margin_units,
        "trials": dict(c.trials),
        "level": c.level,
        "level_text": c.level_text(),
        "refutes": c.refutes,
        "strata": [dict(stratum) for stratum in c.strata],
        "evaluate_doc": (c.evaluate.__doc__ or "").strip(),
    }


def _build():
    from checks.registry import all_claims

    return [_describe(c) for c in all_claims()]


def catalogue():
    """Every claim's description, as a list of dicts in registry order.

    Read from the cache unless this process has loaded the registry already (then building it
    is cheap, and claims registered at run time are included)."""
    from checks import registry

    if registry.loaded():
        return _build()
    path = _cache_dir() / f"catalogue-{_source_key()}.json"
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        pass
    entries = _build()
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(
            "w", dir=path.parent, suffix=".tmp", delete=False, encoding="utf-8"
        ) as fh:
            json.dump(entries, fh)
        os.replace(fh.name, path)
    except OSError:
        pass
    return entries


def entry(claim_id):
    """The description of one claim; an unknown id raises as :func:`checks.registry.get_claim`
    does (with a did-you-mean suggestion). A solver contract (``CONTRACT@SOLVER``) is described
    from the claim built for it."""
    from checks.registry import get_claim, unknown_claim

    if "@" in claim_id:
        return _describe(get_claim(claim_id))
    entries = catalogue()
    for item in entries:
        if item["id"] == claim_id:
            return item
    raise unknown_claim(claim_id, [e["id"] for e in entries])

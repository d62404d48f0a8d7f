"""The claims' catalogue: what ``theorem-check list`` and ``show`` print, without importing the
claim modules (which load scipy, CVXPY and CasADi: about 1.5 s) when nothing changed.

The catalogue is built from the registry and cached as JSON in the user's cache directory
(``$XDG_CACHE_HOME/theorem-check`` or ``~/.cache/theorem-check``), under a key that hashes the
version, every source file of ``checks``, ``solvers`` and ``theory`` (and the
bibliography) and which of the ``audit`` extra's libraries are installed (they decide which
claims exist): an edit anywhere, or an install, rebuilds it, so it is never stale. The claims
a missing library leaves out are cached beside it (:func:`unavailable`). A cache that cannot be
written (a read-only home) only costs the import.
"""

from __future__ import annotations

import hashlib
import json
import os
import pathlib
import tempfile

from checks import __version__ as VERSION

__all__ = ["catalogue", "entry", "unavailable"]

_PACKAGES = ("checks", "solvers", "theory")
_SUFFIXES = (".py", ".bib", ".j2")
# the audit extra's libraries (checks.audit.adapters._IMPORTS): which of them are installed
# decides which claims exist (checks.claims.audit), so it is part of the key
_OPTIONAL_MODULES = ("quantecon", "mdptoolbox", "hiive", "cvxopt")


def _source_key():
    import importlib.util

    from checks.bibliography import _path as bibliography_path

    root = pathlib.Path(__file__).resolve().parents[1]
    digest = hashlib.sha256(VERSION.encode())
    for module in _OPTIONAL_MODULES:
        digest.update(f"{module}={importlib.util.find_spec(module) is not None}".encode())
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
    return _cached("catalogue")


def unavailable():
    """``{claim id: reason}`` for the claims a missing optional dependency leaves out
    (:func:`checks.registry.unavailable_claims`), cached with the catalogue."""
    return _cached("unavailable")


def _built():
    from checks.registry import unavailable_claims

    return {"catalogue": _build(), "unavailable": unavailable_claims()}


def _cached(name):
    """One of the cached files, both built and written together on a miss (building either
    loads the registry, which would leave the other unwritten)."""
    from checks import registry

    if registry.loaded():
        return _built()[name]
    key = _source_key()
    try:
        return json.loads((_cache_dir() / f"{name}-{key}.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        pass
    built = _built()
    try:
        _cache_dir().mkdir(parents=True, exist_ok=True)
        for part, value in built.items():
            with tempfile.NamedTemporaryFile(
                "w", dir=_cache_dir(), suffix=".tmp", delete=False, encoding="utf-8"
            ) as fh:
                json.dump(value, fh)
            os.replace(fh.name, _cache_dir() / f"{part}-{key}.json")
    except OSError:
        pass
    return built[name]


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

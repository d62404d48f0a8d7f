"""Discovery of the claims: every module under ``checks/claims/`` that defines ``CLAIMS``.

Adding a claim means adding one :class:`~checks.claim.Claim` to the ``CLAIMS`` list of one module
there; the CLI, the tests and the reports pick it up with no other edit.
"""

from __future__ import annotations

import difflib
import importlib
import pkgutil

from theory.errors import InvalidArgumentError

__all__ = ["all_claims", "get_claim", "register", "unavailable_claims"]

_extra = {}


_unavailable = {}


def _discover():
    import checks.claims as package

    found = {}
    for info in sorted(pkgutil.iter_modules(package.__path__), key=lambda m: m.name):
        module = importlib.import_module(f"{package.__name__}.{info.name}")
        _unavailable.update(getattr(module, "UNAVAILABLE", {}))
        for claim in getattr(module, "CLAIMS", ()):
            if claim.id in found:
                raise InvalidArgumentError(
                    f"claim id {claim.id!r} is defined twice ({found[claim.id].family} and "
                    f"{info.name})"
                )
            object.__setattr__(claim, "family", claim.family or info.name)
            found[claim.id] = claim
    return found


_cache = None


def all_claims():
    """Every registered claim, in module then definition order."""
    global _cache
    if _cache is None:
        _cache = _discover()
    return list(_cache.values()) + list(_extra.values())


def unavailable_claims():
    """``{claim id: why it cannot run here}`` for the claims a module leaves unregistered
    because an optional dependency is missing (its ``UNAVAILABLE``)."""
    all_claims()
    return dict(_unavailable)


def register(claim):
    """Register a claim from outside ``checks/claims`` (tests, user code); returns it."""
    if any(c.id == claim.id for c in all_claims()):
        raise InvalidArgumentError(f"claim id {claim.id!r} is already registered")
    _extra[claim.id] = claim
    return claim


def unregister(claim_id):
    _extra.pop(claim_id, None)


def get_claim(claim_id):
    """The claim with this id; an unknown id raises with a did-you-mean suggestion. An id
    ``CONTRACT@SOLVER`` is a solver contract, built on demand (:mod:`checks.audit`)."""
    if isinstance(claim_id, str) and "@" in claim_id:
        from checks.audit.contracts import audit_claim

        return audit_claim(claim_id)
    for claim in all_claims():
        if claim.id == claim_id:
            return claim
    raise unknown_claim(claim_id, [c.id for c in all_claims()])


def unknown_claim(claim_id, ids):
    """The error for an id that is not among ``ids``, with a did-you-mean suggestion."""
    close = difflib.get_close_matches(claim_id, ids, n=3, cutoff=0.5)
    hint = f"; did you mean {', '.join(close)}?" if close else ""
    return InvalidArgumentError(f"unknown claim id {claim_id!r}{hint}")


def loaded():
    """Whether this process has imported the claim modules or registered a claim."""
    return _cache is not None or bool(_extra)

"""How many planted bugs does ``theorem-check run --budget quick`` catch?

A mutation campaign over the solvers and formulas the claims rely on. Each *mutant* is one
realistic bug planted by a token-level rewrite of one line of a source file:

=============  =============================================================================
``sign``        a binary ``+`` written ``-`` or back
``transpose``   a ``.T`` dropped
``axis``        ``axis=0`` and ``axis=1`` exchanged
``extremum``    ``max``/``min`` (``argmax``, ``maximum``, ...) exchanged
``boundary``    ``<`` and ``<=`` (``>`` and ``>=``) exchanged
``off-by-one``  a ``+ 1`` or ``- 1`` dropped
``factor``      a one-token factor dropped from a product (a dropped gamma, a missing 1/2)
``divisor``     a one-token divisor dropped (a forgotten normalisation)
``complement``  ``1 - x`` written ``x`` (a probability computed as its complement)
``power``       a ``** k`` or an ``np.sqrt`` dropped
=============  =============================================================================

Docstrings, comments, ``raise`` statements, asserts, the tests of an ``if`` whose body only
raises, lines that read the clock, and functions named for validation or printing are not
mutated (argument validation is tested by the unit tests, not by claims).

Steps
-----
``map``
    Runs every claim's quick trials in this process under ``coverage`` with one dynamic context
    per claim, so that each source line knows which claims execute it.
``generate``
    Enumerates the mutation sites of the given files that lie in functions some quick trial
    executes, and samples ``--per-file`` of them (seeded).
``hunt``
    For each mutant, in a scratch copy of the package: the claims that execute the mutated line
    (every claim, for a line run at import), each on its quick trials at seed 0, stopping at the
    first claim that is not as expected. A mutant whose line no quick trial executes survives
    without running anything: it is a blind spot of the quick budget.
``report``
    The caught fraction per file, and every survivor with its line, to be read: a survivor is
    either a blind spot (fix the claim or the budget) or an equivalent mutant (no behaviour
    changed; say why in the survivor list).

Usage::

    python -m benchmarks.planted_bugs map --data /tmp/quick.coverage
    python -m benchmarks.planted_bugs generate --data /tmp/quick.coverage --per-file 8 \\
        --out /tmp/mutants.jsonl theory/pomdp.py solvers/pomdp.py ...
    python -m benchmarks.planted_bugs hunt /tmp/mutants.jsonl --data /tmp/quick.coverage \\
        --out /tmp/hunt.jsonl --workers 2
    python -m benchmarks.planted_bugs report /tmp/hunt.jsonl
"""

from __future__ import annotations

import argparse
import ast
import io
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
import tokenize
from concurrent.futures import ThreadPoolExecutor, as_completed
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("theory", "solvers", "checks", "benchmarks")
EXTREMA = {
    "max": "min",
    "min": "max",
    "argmax": "argmin",
    "argmin": "argmax",
    "maximum": "minimum",
    "minimum": "maximum",
    "amax": "amin",
    "amin": "amax",
    "nanmax": "nanmin",
    "nanmin": "nanmax",
}
BOUNDARIES = {"<": "<=", "<=": "<", ">": ">=", ">=": ">"}
OPERAND_END = {")", "]"}
# argument validation and printing: the unit tests' business, not the claims'
VALIDATION = re.compile(r"validate|check|repr|__str__|describe")
KEYWORDS = {"and", "or", "not", "in", "is", "if", "else", "return", "lambda", "for", "yield"}


# ---------------------------------------------------------------- where not to mutate


def _protected_lines(tree):
    """Lines of docstrings, raises, asserts and raise-only ``if`` tests."""
    lines = set()

    def span(node):
        return range(node.lineno, (node.end_lineno or node.lineno) + 1)

    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if isinstance(body, list) and body:
            first = body[0]
            if (
                isinstance(first, ast.Expr)
                and isinstance(first.value, ast.Constant)
                and isinstance(first.value.value, str)
            ):
                lines.update(span(first))
        if isinstance(node, (ast.Raise, ast.Assert)):
            lines.update(span(node))
        if isinstance(node, ast.If) and all(isinstance(s, ast.Raise) for s in node.body):
            lines.update(span(node.test))
        if isinstance(node, ast.JoinedStr):
            lines.update(span(node))
    return lines


def _function_spans(tree):
    """(first line, last line, qualified name) of every function, innermost last."""
    spans = []

    def visit(node, prefix):
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                name = f"{prefix}{child.name}"
                if not isinstance(child, ast.ClassDef):
                    spans.append((child.lineno, child.end_lineno, name))
                visit(child, name + ".")
            else:
                visit(child, prefix)

    visit(tree, "")
    return spans


def _function_of(spans, line):
    inside = [s for s in spans if s[0] <= line <= s[1]]
    return max(inside, key=lambda s: s[0]) if inside else None


# ---------------------------------------------------------------- mutation sites


def _is_operand_end(token):
    if token.type == tokenize.NUMBER:
        return True
    if token.type == tokenize.NAME:
        return token.string not in KEYWORDS
    return token.type == tokenize.OP and token.string in OPERAND_END


def _single_operand(tokens, i):
    """Is ``tokens[i]`` an operand standing alone (a name or number not followed by a call,
    subscript or attribute)?"""
    tok = tokens[i]
    if tok.type not in (tokenize.NAME, tokenize.NUMBER) or tok.string in KEYWORDS:
        return False
    nxt = tokens[i + 1] if i + 1 < len(tokens) else None
    return not (nxt is not None and nxt.type == tokenize.OP and nxt.string in "([.")


def _sites(source):
    """Yield ``(line, col_start, col_end, replacement, kind)`` for every mutation site."""
    tokens = [
        t
        for t in tokenize.generate_tokens(io.StringIO(source).readline)
        if t.type not in (tokenize.NL, tokenize.NEWLINE, tokenize.COMMENT, tokenize.INDENT)
        and t.type != tokenize.DEDENT
    ]
    for i, tok in enumerate(tokens):
        prev = tokens[i - 1] if i else None
        nxt = tokens[i + 1] if i + 1 < len(tokens) else None
        row, col = tok.start
        if tok.type == tokenize.OP and tok.string in "+-" and prev and _is_operand_end(prev):
            if prev.end[0] == row and nxt and nxt.start[0] == row:
                other = "-" if tok.string == "+" else "+"
                yield row, col, tok.end[1], other, "sign"
                if nxt.type == tokenize.NUMBER and nxt.string in ("1", "1.0"):
                    yield row, prev.end[1], nxt.end[1], "", "off-by-one"
            if (
                tok.string == "-"
                and prev.type == tokenize.NUMBER
                and prev.string in ("1", "1.0")
                and i >= 2
                and not _is_operand_end(tokens[i - 2])
                and not (tokens[i - 2].type == tokenize.OP and tokens[i - 2].string in "*/")
                and nxt.start[0] == row
                and prev.start[0] == row
            ):
                yield row, prev.start[1], nxt.start[1], "", "complement"
        elif tok.type == tokenize.OP and tok.string == "." and nxt is not None:
            if nxt.type == tokenize.NAME and nxt.string == "T" and nxt.start[0] == row:
                yield row, col, nxt.end[1], "", "transpose"
        elif tok.type == tokenize.NAME and tok.string == "axis" and nxt and nxt.string == "=":
            value = tokens[i + 2] if i + 2 < len(tokens) else None
            if value is not None and value.type == tokenize.NUMBER and value.string in "01":
                other = "1" if value.string == "0" else "0"
                yield value.start[0], value.start[1], value.end[1], other, "axis"
        elif tok.type == tokenize.NAME and tok.string in EXTREMA and nxt and nxt.string == "(":
            yield row, col, tok.end[1], EXTREMA[tok.string], "extremum"
        elif tok.type == tokenize.OP and tok.string in BOUNDARIES:
            yield row, col, tok.end[1], BOUNDARIES[tok.string], "boundary"
        elif tok.type == tokenize.OP and tok.string == "*" and prev and nxt:
            # "a * b": drop "a *" when a is a lone operand after an operator, or "* b"
            before = tokens[i - 2] if i >= 2 else None
            if (
                _single_operand(tokens, i - 1)
                and before is not None
                and before.type == tokenize.OP
                and before.string in "(+-=,*/"
                and prev.start[0] == row
                and nxt.start[0] == row
            ):
                yield row, prev.start[1], nxt.start[1], "", "factor"
            elif _single_operand(tokens, i + 1) and nxt.start[0] == row and prev.end[0] == row:
                yield row, prev.end[1], nxt.end[1], "", "factor"
        elif tok.type == tokenize.OP and tok.string == "/" and prev and nxt:
            if _single_operand(tokens, i + 1) and nxt.start[0] == row and prev.end[0] == row:
                yield row, prev.end[1], nxt.end[1], "", "divisor"
        elif tok.type == tokenize.OP and tok.string == "**" and prev and nxt:
            if nxt.type == tokenize.NUMBER and nxt.start[0] == row and prev.end[0] == row:
                yield row, prev.end[1], nxt.end[1], "", "power"
        elif tok.type == tokenize.NAME and tok.string == "sqrt" and prev and prev.string == ".":
            owner = tokens[i - 2] if i >= 2 else None
            if owner is not None and owner.string in ("np", "math") and owner.start[0] == row:
                yield row, owner.start[1], tok.end[1], "", "power"


def mutation_sites(path, source=None):
    """Every mutation site of one file (``source``: its text, read from ``path`` by default)
    outside protected lines, with its function."""
    source = (ROOT / path).read_text() if source is None else source
    tree = ast.parse(source)
    protected = _protected_lines(tree)
    spans = _function_spans(tree)
    lines = source.splitlines()
    sites = []
    for row, start, end, replacement, kind in _sites(source):
        text = lines[row - 1]
        if row in protected or "perf_counter" in text:  # wall times are reported, not checked
            continue
        mutated = text[:start] + replacement + text[end:]
        if mutated == text:
            continue
        function = _function_of(spans, row)
        sites.append(
            {
                "file": str(path),
                "line": row,
                "kind": kind,
                "function": function[2] if function else None,
                "original": text.strip(),
                "mutated": mutated.strip(),
                "text": mutated,
            }
        )
    return sites


def _with_mutant(source, site):
    """``source`` with the mutant's line in place of the original."""
    lines = source.splitlines(keepends=True)
    newline = "\n" if lines[site["line"] - 1].endswith("\n") else ""
    lines[site["line"] - 1] = site["text"] + newline
    return "".join(lines)


def _compiles(source, site):
    try:
        ast.parse(_with_mutant(source, site))
    except SyntaxError:
        return False
    return True


# ---------------------------------------------------------------- coverage map


def _coverage_map(data_file):
    """``{(file, line): [claim ids]}`` from a map run; ``"*"`` for lines run at import."""
    import coverage

    data = coverage.CoverageData(basename=str(data_file))
    data.read()
    out = {}
    for measured in data.measured_files():
        parts = Path(measured).parts
        # relative to the package root of the run that measured it (maybe another checkout)
        first = next(i for i, part in enumerate(parts) if part in PACKAGES)
        rel = str(Path(*parts[first:]))
        contexts = data.contexts_by_lineno(measured)
        for line, names in contexts.items():
            claims = sorted({n for n in names if n and n != "import"})
            if "import" in names or "" in names:
                claims = ["*"]
            out[(rel, line)] = claims
    compiled = Path(str(data_file) + ".compiled.json")
    if compiled.exists():
        for (rel, line), claims in _compiled_lines(json.loads(compiled.read_text())).items():
            out[(rel, line)] = sorted(set(out.get((rel, line), [])) | set(claims))
    return out


def _compiled_lines(callers):
    """``{(file, line): [claim ids]}`` for the numba kernels of ``solvers/_compiled.py``, which
    coverage cannot trace (they run as machine code): every line of a kernel the claims called
    is theirs, and every line of a helper (a compiled function no claim calls directly, only
    other kernels) belongs to every claim that called any kernel."""
    import inspect

    import solvers._compiled as compiled

    rel = "solvers/_compiled.py"
    everyone = sorted({c for claims in callers.values() for c in claims})
    out = {}
    for name, value in vars(compiled).items():
        function = getattr(value, "py_func", None)
        if function is None:
            continue
        lines, first = inspect.getsourcelines(function)
        claims = callers.get(name, everyone)
        for line in range(first, first + len(lines)):
            out[(rel, line)] = claims
    return out


def _record_compiled_callers(current_claim):
    """Wrap every kernel of ``solvers._compiled`` that the solvers call (as module attributes)
    so that each call records the claim running: ``{kernel: [claim ids]}``, filled as the map
    runs."""
    import solvers._compiled as compiled

    callers = {}
    for name, value in list(vars(compiled).items()):
        if getattr(value, "py_func", None) is None or name.startswith("_"):
            continue

        def recorded(*args, _kernel=value, _name=name, **kwargs):
            callers.setdefault(_name, set()).add(current_claim[0])
            return _kernel(*args, **kwargs)

        setattr(compiled, name, recorded)
    return callers


def cmd_map(args):
    import coverage

    cov = coverage.Coverage(
        data_file=args.data,
        source=[str(ROOT / p) for p in ("theory", "solvers", "checks")],
    )
    cov.start()
    cov.switch_context("import")
    from checks.registry import all_claims
    from checks.runner import run_trial

    claims = all_claims()
    seconds = {}
    current = [None]
    callers = _record_compiled_callers(current)
    for k, claim in enumerate(claims, 1):
        cov.switch_context(claim.id)
        current[0] = claim.id
        start = time.perf_counter()
        for t in range(claim.trials["quick"]):
            run_trial(claim.id, 0, t, "quick")
        seconds[claim.id] = time.perf_counter() - start
        print(f"[{k}/{len(claims)}] {claim.id}", file=sys.stderr, flush=True)
    cov.stop()
    cov.save()
    Path(str(args.data) + ".seconds.json").write_text(json.dumps(seconds, indent=1))
    Path(str(args.data) + ".compiled.json").write_text(
        json.dumps({name: sorted(claims) for name, claims in callers.items()}, indent=1)
    )


def cmd_generate(args):
    import numpy as np

    coverage_map = _coverage_map(args.data)
    rng = np.random.default_rng(args.seed)
    out = []
    for path in args.files:
        source = (ROOT / path).read_text()
        sites = [s for s in mutation_sites(path, source) if _compiles(source, s)]
        executed_functions = {
            s["function"] for s in sites if (path, s["line"]) in coverage_map and s["function"]
        }
        candidates = [
            s
            for s in sites
            if s["function"] in executed_functions and not VALIDATION.search(s["function"])
        ]
        pick = rng.permutation(len(candidates))[: args.per_file]
        for k in sorted(pick):
            site = dict(candidates[k])
            site["id"] = f"{path}:{site['line']}:{site['kind']}:{len(out)}"
            out.append(site)
        print(
            f"{path}: {len(sites)} sites, {len(candidates)} in executed functions", file=sys.stderr
        )
    with open(args.out, "w") as f:
        for site in out:
            f.write(json.dumps(site) + "\n")
    print(f"{len(out)} mutants in {args.out}", file=sys.stderr)


# ---------------------------------------------------------------- hunting


def _scratch_copy(site):
    where = Path(tempfile.mkdtemp(prefix="mutant-"))
    for package in PACKAGES:
        shutil.copytree(
            ROOT / package, where / package, ignore=shutil.ignore_patterns("__pycache__")
        )
    target = where / site["file"]
    target.write_text(_with_mutant(target.read_text(), site))
    return where


def _hunt_one(site, claims, timeout):
    if not claims:
        return {**site, "caught_by": None, "reached": False, "seconds": 0.0}
    where = _scratch_copy(site)
    start = time.perf_counter()
    env = {**os.environ, "PYTHONPATH": str(where), "PYTHONDONTWRITEBYTECODE": "1"}
    command = [sys.executable, "-m", "benchmarks.planted_bugs", "_claims", *claims]
    try:
        done = subprocess.run(
            command, cwd=where, env=env, capture_output=True, text=True, timeout=timeout
        )
        lines = done.stdout.strip().splitlines()
        if done.returncode != 0 or not lines:
            caught = "import or crash: " + (done.stderr.strip().splitlines() or ["?"])[-1]
        else:
            caught = json.loads(lines[-1])["caught_by"]
    except subprocess.TimeoutExpired:
        caught = f"timeout after {timeout} s"
    finally:
        shutil.rmtree(where, ignore_errors=True)
    return {
        **site,
        "caught_by": caught,
        "reached": True,
        "claims_run": len(claims),
        "seconds": round(time.perf_counter() - start, 1),
    }


def cmd_claims(args):
    """Worker: the first of ``args.claims`` whose quick run is not as expected."""
    from checks.registry import get_claim
    from checks.runner import run_trial, summarize

    caught = None
    for claim_id in args.claims:
        claim = get_claim(claim_id)
        records = [run_trial(claim_id, 0, t, "quick") for t in range(claim.trials["quick"])]
        if summarize(claim, records)["verdict"] != "as-expected":
            caught = claim_id
            break
    print(json.dumps({"caught_by": caught}))


def cmd_hunt(args):
    from checks.registry import all_claims

    every = [c.id for c in all_claims()]
    cost_file = Path(str(args.data) + ".seconds.json")
    cost = json.loads(cost_file.read_text()) if cost_file.exists() else {}
    coverage_map = _coverage_map(args.data)
    sites = [json.loads(line) for line in open(args.mutants)]
    done = set()
    if os.path.exists(args.out):
        done = {json.loads(line)["id"] for line in open(args.out)}
    todo = [s for s in sites if s["id"] not in done]

    def claims_for(site):
        # a mutant may name its claims (one carried over to an edited file, whose lines moved)
        found = site.get("claims") or coverage_map.get((site["file"], site["line"]), [])
        if found == ["*"]:
            return every
        # the cheapest claims first, so that a caught mutant costs little
        return sorted(found, key=lambda c: cost.get(c, 0.0))

    def one(site):
        return _hunt_one(site, claims_for(site), args.timeout)

    with ThreadPoolExecutor(args.workers) as pool, open(args.out, "a") as out:
        # written as each finishes, so that an interrupted hunt keeps all it has found
        finished = as_completed([pool.submit(one, site) for site in todo])
        for k, result in enumerate((f.result() for f in finished), 1):
            out.write(json.dumps(result) + "\n")
            out.flush()
            status = result["caught_by"] or ("SURVIVED" if result["reached"] else "NOT REACHED")
            print(
                f"[{k}/{len(todo)}] {result['id']}: {status} ({result['seconds']} s)",
                file=sys.stderr,
                flush=True,
            )


def cmd_report(args):
    results = [json.loads(line) for line in open(args.results)]
    by_file = {}
    for r in results:
        by_file.setdefault(r["file"], []).append(r)
    total = caught = 0
    print(f"{'file':40s} {'mutants':>7s} {'caught':>6s}")
    for path, rows in sorted(by_file.items()):
        n_caught = sum(1 for r in rows if r["caught_by"])
        total += len(rows)
        caught += n_caught
        print(f"{path:40s} {len(rows):7d} {n_caught:6d}")
    print(f"{'all':40s} {total:7d} {caught:6d}  ({100.0 * caught / max(total, 1):.0f} %)")
    print("\nsurvivors:")
    for r in results:
        if not r["caught_by"]:
            reach = "ran" if r["reached"] else "not reached"
            print(f"  {r['file']}:{r['line']} [{r['kind']}, {reach}] in {r['function']}")
            print(f"      - {r['original']}\n      + {r['mutated']}")


def main(argv=None):
    parser = argparse.ArgumentParser(
        prog="python -m benchmarks.planted_bugs",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("map")
    p.add_argument("--data", required=True)
    p.set_defaults(run=cmd_map)
    p = sub.add_parser("generate")
    p.add_argument("files", nargs="+")
    p.add_argument("--data", required=True)
    p.add_argument("--per-file", type=int, default=8)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", required=True)
    p.set_defaults(run=cmd_generate)
    p = sub.add_parser("hunt")
    p.add_argument("mutants")
    p.add_argument("--data", required=True)
    p.add_argument("--out", required=True)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--timeout", type=float, default=900.0)
    p.set_defaults(run=cmd_hunt)
    p = sub.add_parser("report")
    p.add_argument("results")
    p.set_defaults(run=cmd_report)
    p = sub.add_parser("_claims")
    p.add_argument("claims", nargs="+")
    p.set_defaults(run=cmd_claims)
    args = parser.parse_args(argv)
    args.run(args)


if __name__ == "__main__":
    main()

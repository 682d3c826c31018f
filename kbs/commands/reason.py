"""Reason locally on theory files and facts (no network).

Loads THEORY and MORE_FILES (rules, facts, @include'd files), adds each --fact as a strict fact,
grounds, and tags every literal of the grounded theory and its complement with +D/-D/+d/-d.
A literal in neither +d nor -d is undecided.

  kbs reason theories/pour.dfl --fact 'near(cup,bowl)' --json
  kbs reason t.dfl --ambiguity blocking --team-defeat off --well-founded off
  kbs reason t.dfl --engine python          # the pure-Python reference engine
  kbs reason t.dfl --ask 'canPourTo(?s, cup)' --explain 'P_increaseTilting(cup)' --dot proof.dot

--json prints one object: "+D", "-D", "+d", "-d" (sorted canonical literals), "perform" and
"query" (the +d P_ / Q_ literals, prefix stripped), "stats" (rule and literal counts, parse /
ground / infer milliseconds), and "answers" for --ask, "explanation" for --explain.
On a theory error: exit 2, the file:line:col lines on stderr, nothing on stdout. A theory with
no rule that can conclude a motion primitive (``P_...``), which the reasoner service refuses to
serve, is reasoned on with a warning; ``--strict`` makes it an error.

--json without --ask/--explain/--dot, on the native engine, goes by the compiled bulk path
(``reasoner/bulk.py``: no Python object per rule) whenever it can be sure of the same output;
otherwise (templates, @include, anything unusual) the Python path runs, with its diagnostics.
"""

from __future__ import annotations

import argparse
import sys


def parents() -> list[argparse.ArgumentParser]:
    """Facts, questions and options, shared with ``kbs query`` (kbs/commands/common.py)."""
    from kbs.commands.common import inference_parent

    return [inference_parent(local=True)]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The `kbs reason` options of its own (see the module docstring)."""
    parser.add_argument("theory", metavar="THEORY", help="theory file (.dfl)")
    parser.add_argument("more", metavar="MORE_FILES", nargs="*", help="more rule or fact files")
    parser.add_argument(
        "--dot",
        metavar="FILE",
        help="write the proof graph of the --explain literal(s) as Graphviz DOT",
    )
    parser.add_argument(
        "--strict",
        action="store_true",
        help="treat warnings (duplicate labels, unbound head variables, no P_ rule) as errors",
    )


def _options(args: argparse.Namespace):
    """The reasoning options of the command line (``reasoner.Options``)."""
    from reasoner import Options

    return Options(
        ambiguity=args.ambiguity,
        team_defeat=args.team_defeat == "on",
        well_founded=args.well_founded == "on",
        engine=args.engine,
    )


def _run_bulk(args: argparse.Namespace) -> int | None:
    """``--json`` by the compiled bulk path; None when it declines (nothing printed then).

    A theory the bulk path reads has no warning of its own (those lines make it decline); the
    one left is "no rule concludes a motion primitive", printed as the Python path prints it.
    ``--goals`` changes nothing on a theory without templates, which is all this path reads.
    """
    if not args.json or args.ask or args.explain or args.dot or args.engine == "python":
        return None
    from reasoner import TheoryError, bulk, native, parse_literal
    from reasoner.loader import NO_PRIMITIVE
    from reasoner.syntax import Diagnostic

    if not native.available():
        return None
    theory = bulk.load([args.theory, *args.more])
    if isinstance(theory, str):
        return None
    if args.strict and theory.primitive_rules == 0:
        return None  # an error: the Python path reports it
    try:
        facts = [str(parse_literal(f)) for f in args.fact]
    except TheoryError as err:
        for d in err.diagnostics:
            print(str(d), file=sys.stderr)
        return 2
    if theory.reason(facts, _options(args)) is not None:
        return None
    if theory.primitive_rules == 0:
        print(Diagnostic(args.theory, 1, 1, NO_PRIMITIVE, "warning").format(), file=sys.stderr)
    theory.write_json(sys.stdout)
    return 0


def run(args: argparse.Namespace) -> int:
    """Load, reason, print; 2 on a theory or fact error."""
    done = _run_bulk(args)
    if done is not None:
        return done
    from reasoner import TheoryError, load_theory, parse_literal
    from reasoner.loader import serving_problems

    try:
        theory = load_theory([args.theory, *args.more], strict=args.strict)
        for f in args.fact:
            parse_literal(f)
        for p in args.ask:
            parse_literal(p, allow_variables=True)
        for e in args.explain:
            parse_literal(e)
        # a theory the reasoner service would refuse: a warning here, an error with --strict
        problems = serving_problems(theory, "error" if args.strict else "warning")
        if args.strict and problems:
            raise TheoryError(problems)
    except TheoryError as err:
        for d in err.diagnostics:
            print(str(d), file=sys.stderr)
        return 2
    for w in [*theory.warnings, *problems]:
        print(w.format(), file=sys.stderr)
    options = _options(args)
    goals = tuple(args.goals) if args.goals else None
    result = theory.reason(args.fact, options=options, goals=goals, demand_min_facts=0)
    explanations = [result.explain(e) for e in args.explain]
    if args.dot:
        if not explanations:
            print("kbs reason: --dot needs --explain LITERAL", file=sys.stderr)
            return 2
        with open(args.dot, "w", encoding="utf-8") as fh:
            for ex in explanations:
                fh.write(ex.to_dot())
    if args.json:
        out = result.to_json(asks=args.ask)
        if explanations:
            out["explanation"] = [ex.to_json() for ex in explanations]
        result.write_json(out, sys.stdout)
        return 0
    _print_table(result, args.ask)
    for ex in explanations:
        print()
        print(ex.to_text())
    return 0


def _print_table(result, asks: list[str]) -> None:
    """A readable table: one literal a line with its tags, then primitives and queries."""
    texts = result.texts
    ids = sorted(result.literal_ids(), key=lambda i: texts[i])
    width = max((len(texts[i]) for i in ids), default=7)
    print(f"{'literal':<{width}}  D   d")
    for i in ids:
        tags = result.tags_of(i)
        dd = "+D" if "+D" in tags else "-D" if "-D" in tags else " ?"
        d = "+d" if "+d" in tags else "-d" if "-d" in tags else " ?"
        print(f"{texts[i]:<{width}}  {dd}  {d}")
    print()
    print("perform:", ", ".join(result.perform) or "(none)")
    print("query:  ", ", ".join(result.query) or "(none)")
    s = result.stats()
    print(
        f"{s['rules']} rules as written, {s['ground_rules']} ground, {s['literals']} literals; "
        f"parse {s['parse_ms']:.1f} ms, ground {s['ground_ms']:.1f} ms, "
        f"infer {s['infer_ms']:.1f} ms"
    )
    for p in asks:
        print()
        print(f"? {p}")
        answers = result.ask(p)
        for a in answers:
            b = ", ".join(f"{k}={v}" for k, v in a.bindings.items())
            tags = " ".join(t for t in ("+D", "-D", "+d", "-d") if t in a.tags)
            print(f"  {a.literal}  {{{b}}}  {tags}")
        if not answers:
            print("  (no match)")

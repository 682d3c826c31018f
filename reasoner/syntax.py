"""The DFL theory language: a line scanner with precise ``file:line:col`` diagnostics.

One syntax for the files of the authors' reasoner (silkie) and of SPINdle::

    label: body1, body2 => head      # defeasible rule ("->" strict, "~>" defeater)
    r: => a0                         # empty body; 0-ary literals are `a0` or `a0()`
    -> p(a)    => p(a)    >> p(a)    # facts (`-> -p(a)` a negated one)
    r1 > r2                          # superiority (`r1 > r2 > r3` is a chain)
    @include "shared.dfl"            # another file, relative to this one; cycles refused

`-` negates, `?x` is a variable, `#` comments to the end of the line, spaces are free between
tokens, labels are any word (`18b`, `p_0`, `25a`).

Why a hand-written scanner and not lark: the benchmark parses files of 1e6 rules and the budget is
5 us per rule end to end. Measured here (CPU time, 20,000 lines ``r1: a2, p(x1, y) => a1``, a
loaded machine): a lark LALR grammar of this language takes ~95 us per line just to build the
tree; the compiled regular expression that matches a whole well-formed line takes ~4 us on the
same lines and ~1.5 us on propositional ones (chain, dag). So every line first tries that one
expression (the fast path); a line it does not match goes to a small tokenizer + recursive-descent
parser (the slow path, ~40 us a line) that accepts the unusual but valid forms (rule templates
with variables, multi-literal heads, chained superiority, @include) or reports exactly what is
wrong and where. Both paths build the same records, and the tests parse the same lines both ways.

Errors (the theory is refused, every one is reported): unbalanced parentheses, unknown arrow,
superiority naming an unknown label, a fact with a variable, an empty literal or argument, a line
that is none of the forms above, an include that cannot be read or that closes a cycle.
Warnings (it loads; ``strict=True`` makes them errors): a duplicate label (both rules kept, the
later renamed ``label@2``), a head variable not bound in the body (that rule is skipped), a missing
comma between two body literals, several head literals (split into one rule each), a cycle in the
superiority relation.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

STRICT, DEFEASIBLE, DEFEATER = 0, 1, 2
ARROWS = {"->": STRICT, "=>": DEFEASIBLE, "~>": DEFEATER}
KIND_ARROW = {v: k for k, v in ARROWS.items()}


@dataclass(frozen=True)
class Diagnostic:
    """An error or warning at a place in a theory file; ``str(d)`` is ``file:line:col: message``."""

    file: str
    line: int
    col: int
    message: str
    severity: str = "error"

    def __str__(self) -> str:
        return f"{self.file}:{self.line}:{self.col}: {self.message}"

    def format(self) -> str:
        """The compiler-style line: ``file:line:col: error: message`` (or ``warning:``)."""
        return f"{self.file}:{self.line}:{self.col}: {self.severity}: {self.message}"


class TheoryError(ValueError):
    """A theory (or a literal) was refused; ``diagnostics`` lists every error found."""

    def __init__(self, diagnostics: list[Diagnostic]):
        self.diagnostics = list(diagnostics)
        super().__init__("\n".join(str(d) for d in self.diagnostics))


def decode_utf8(raw: bytes, filename: str) -> str:
    """The text of a theory file's bytes; TheoryError at the first byte that is not UTF-8.

    The diagnostic names the line and column (in characters, from 1) where the bad byte sits and
    the byte itself, so a binary file or one saved in Latin-1 is a place to fix, not a traceback.
    """
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        start = exc.start
    line = raw.count(b"\n", 0, start) + 1
    line_start = raw.rfind(b"\n", 0, start) + 1
    col = len(raw[line_start:start].decode("utf-8", "replace")) + 1
    msg = f"not UTF-8 text: byte 0x{raw[start]:02x} cannot be decoded (save the file as UTF-8)"
    raise TheoryError([Diagnostic(filename, line, col, msg)])


def check_text(text: str, filename: str) -> None:
    """TheoryError at the first character of ``text`` that UTF-8 cannot encode (a lone surrogate).

    Only a text handed in from Python can hold one (the wire decodes strict UTF-8); it would
    otherwise fail later, when the library hashes the text into its version.
    """
    try:
        text.encode("utf-8")
    except UnicodeEncodeError as exc:
        start = exc.start
    else:
        return
    line = text.count("\n", 0, start) + 1
    col = start - (text.rfind("\n", 0, start) + 1) + 1
    msg = f"not valid text: U+{ord(text[start]):04X} cannot be encoded as UTF-8"
    raise TheoryError([Diagnostic(filename, line, col, msg)])


@dataclass(frozen=True)
class Literal:
    """A literal: ``neg`` + predicate + arguments (variables start with ``?``).

    ``str()`` is the canonical text: ``p(a,b)``, ``-p(a,b)``, bare ``p`` for 0-ary.
    """

    pred: str
    args: tuple[str, ...] = ()
    neg: bool = False

    def __str__(self) -> str:
        body = f"{self.pred}({','.join(self.args)})" if self.args else self.pred
        return "-" + body if self.neg else body

    @property
    def signature(self) -> tuple[str, int]:
        """The predicate as grounding sees it: a negated literal is its own predicate."""
        return ("-" + self.pred if self.neg else self.pred, len(self.args))

    @property
    def variables(self) -> tuple[str, ...]:
        return tuple(a for a in self.args if a.startswith("?"))


def literal_from_canonical(text: str) -> Literal:
    """Split a canonical literal text (no spaces, as produced by this module) back into parts."""
    neg = text.startswith("-")
    if neg:
        text = text[1:]
    lp = text.find("(")
    if lp < 0:
        return Literal(text, (), neg)
    return Literal(text[:lp], tuple(text[lp + 1 : -1].split(",")), neg)


def complement_text(text: str) -> str:
    """Canonical text of the complementary literal."""
    return text[1:] if text.startswith("-") else "-" + text


#: A ground rule (no variables) as written, its literals as canonical texts: the tuple
#: (label, kind, head, body, file_index, line), file_index into ParsedTheory.files. Readers unpack
#: it with these names or index it with the constants below. A plain tuple and not a NamedTuple:
#: a tuple subclass costs ~0.1 us more a rule to build and misses CPython's fast paths for tuples
#: when read, +2-3% instructions to load and reason on chain(1e5) (BENCHMARKS.md, reasoner).
GroundRule = tuple[str | None, int, str, tuple[str, ...], int, int]
LABEL, KIND, HEAD, BODY, FILE_INDEX, LINE = range(6)


@dataclass
class RuleRecord:
    """A rule with variables (a template) as written; ``head``/``body`` are Literals."""

    label: str | None
    kind: int
    head: Literal
    body: tuple[Literal, ...]
    file: str
    line: int

    def __str__(self) -> str:
        lab = f"{self.label}: " if self.label else ""
        body = ", ".join(str(b) for b in self.body)
        return f"{lab}{body}{' ' if body else ''}{KIND_ARROW[self.kind]} {self.head}"


@dataclass
class ParsedTheory:
    """Everything read from a set of files: rules, superiority, notes."""

    ground: list[GroundRule] = field(default_factory=list)
    templates: list[RuleRecord] = field(default_factory=list)
    superiority: list[tuple[str, str, int, int, int, int]] = field(default_factory=list)
    files: list[str] = field(default_factory=list)
    errors: list[Diagnostic] = field(default_factory=list)
    warnings: list[Diagnostic] = field(default_factory=list)
    skipped_labels: set[str] = field(default_factory=set)  # rules skipped with a warning


# ---------------------------------------------------------------------------------------------
# Fast path: one regular expression per well-formed line.

_NAME = r"[^\W\d]\w*|\d\w*"  # a word; predicates and labels may start with a digit (`18b`)
#: An argument: ``?var``, or a constant of word characters and dots with ``:`` or ``-`` inside
#: (silkie's WordNet-style ``dfl:plastic_cup.n.wn.artifact``, ``x-1``), never at its ends.
_TERM = r"(?:\?[\w.]+|[\w.]+(?:[:-][\w.]+)*)"
_LIT = rf"-?\s*(?:{_NAME})(?:\s*\(\s*(?:{_TERM}(?:\s*,\s*{_TERM})*)?\s*\))?"
_RULE_RE = re.compile(
    rf"\s*(?:([\w.]+)\s*:)?\s*((?:{_LIT})(?:\s*,\s*(?:{_LIT}))*)?\s*(->|=>|~>)\s*({_LIT})\s*\Z"
)
_LIT_RE = re.compile(_LIT)
_FACT_RE = re.compile(rf"\s*>>\s*({_LIT})\s*\Z")
_SUP_RE = re.compile(r"\s*([\w.]+)\s*>\s*([\w.]+)\s*\Z")
_WS_RE = re.compile(r"\s+")


def _canon(token: str) -> str:
    """Canonical text of a literal token matched by ``_LIT`` (whitespace dropped, ``p()`` -> p)."""
    if " " in token or "\t" in token:
        token = _WS_RE.sub("", token)
    if token.endswith("()"):
        token = token[:-2]
    return token


# ---------------------------------------------------------------------------------------------
# Slow path: tokens with columns, then a small recursive-descent parser.

_TOKEN_RE = re.compile(
    r"""(?P<ws>\s+)|(?P<sym>[-=~<>]+)|(?P<colon>:)|(?P<comma>,)|(?P<lp>\()|(?P<rp>\))
    |(?P<var>\?[\w.]*)|(?P<name>[\w.]+)|(?P<str>"[^"]*"?)|(?P<at>@\w*)|(?P<other>.)""",
    re.VERBOSE,
)


class _LineError(Exception):
    def __init__(self, col: int, message: str):
        self.col, self.message = col, message


def _tokenize(line: str) -> list[tuple[str, str, int]]:
    """(kind, text, 1-based column) tokens; operator runs are split into arrows and negations.

    Between parentheses a ``:`` or ``-`` with a name straight before and after it (no space) is
    part of one constant (``dfl:cup.n.wn.artifact``); elsewhere ``:`` ends a label and ``-``
    negates.
    """
    out: list[tuple[str, str, int]] = []
    depth = 0
    for m in _TOKEN_RE.finditer(line):
        kind = m.lastgroup
        text = m.group()
        col = m.start() + 1
        if kind == "ws":
            continue
        if kind == "lp":
            depth += 1
        elif kind == "rp":
            depth = max(0, depth - 1)
        if (
            depth > 0
            and kind == "name"
            and len(out) >= 2
            and out[-1][0] in ("colon", "neg")
            and out[-2][0] == "name"
            and out[-1][2] == out[-2][2] + len(out[-2][1])
            and col == out[-1][2] + 1
        ):
            joint = out[-2][1] + out[-1][1] + text
            out[-2:] = [("name", joint, out[-2][2])]
            continue
        if kind == "sym":
            out.extend(_split_symbols(text, col, line, m.end()))
            continue
        out.append((kind, text, col))
    return out


def _split_symbols(run: str, col: int, line: str, end: int) -> list[tuple[str, str, int]]:
    """Classify a run of ``-=~<>`` characters: arrows, ``>`` (superiority), ``-`` (negation)."""
    known = ("->", "=>", "~>", ">>", ">")
    if run == "-":
        return [("neg", "-", col)]
    if run in known:
        return [("arrow" if run != ">" else "gt", run, col)]
    # `=>-b`: an arrow directly followed by the negation of the head
    if run.endswith("-") and run[:-1] in known and end < len(line) and line[end] not in " \t":
        head = run[:-1]
        return [("arrow" if head != ">" else "gt", head, col), ("neg", "-", col + len(head))]
    raise _LineError(col, f"unknown arrow '{run}' (use '=>', '->', '~>', '>>' or '>')")


class _LineParser:
    """Parses one line's tokens; collects warnings; raises _LineError on the first error."""

    def __init__(self, tokens: list[tuple[str, str, int]], line_len: int):
        self.toks = tokens
        self.i = 0
        self.end_col = line_len + 1
        self.warnings: list[tuple[int, str]] = []
        self.all_arg_cols: list[list[int]] = []
        self.head_cols: dict[int, list[int]] = {}

    def peek(self, k: int = 0) -> tuple[str, str, int]:
        j = self.i + k
        return self.toks[j] if j < len(self.toks) else ("eol", "", self.end_col)

    def take(self) -> tuple[str, str, int]:
        t = self.peek()
        self.i += 1
        return t

    def literal(self, what: str) -> tuple[Literal, int]:
        """``-? name ( '(' args? ')' )?`` with the column where it starts.

        The columns of the arguments are left in ``self.arg_cols`` (for diagnostics).
        """
        kind, text, col = self.peek()
        start = col
        neg = False
        if kind == "neg":
            self.take()
            neg = True
            kind, text, col = self.peek()
            if kind == "neg":
                raise _LineError(col, "double negation '--' (write the literal once, with one '-')")
        if kind in ("comma", "arrow", "eol", "gt", "colon"):
            raise _LineError(col, f"empty literal: expected {what} here")
        if kind == "rp":
            raise _LineError(col, "unbalanced parentheses: ')' without a matching '('")
        if kind == "lp":
            raise _LineError(col, "empty literal: '(' without a predicate name before it")
        if kind == "var":
            raise _LineError(col, f"a variable '{text}' cannot be a predicate")
        if kind != "name":
            raise _LineError(col, f"unexpected '{text}': expected {what}")
        self.take()
        pred = text
        args: list[str] = []
        self.arg_cols: list[int] = []
        if self.peek()[0] == "lp":
            _, _, lp_col = self.take()
            if self.peek()[0] == "rp":
                self.take()
            else:
                while True:
                    k, t, c = self.peek()
                    if k in ("name", "var"):
                        if k == "var" and len(t) == 1:
                            raise _LineError(c, "a variable needs a name after '?'")
                        self.take()
                        args.append(t)
                        self.arg_cols.append(c)
                    elif k in ("comma", "rp"):
                        raise _LineError(c, "empty argument")
                    elif k == "eol" or k == "arrow":
                        raise _LineError(lp_col, "unbalanced parentheses: '(' is never closed")
                    elif k == "lp":
                        raise _LineError(c, "nested parentheses: arguments are constants or ?vars")
                    else:
                        raise _LineError(c, f"unexpected '{t}' in the arguments of '{pred}'")
                    k, t, c = self.peek()
                    if k == "comma":
                        self.take()
                        continue
                    if k == "rp":
                        self.take()
                        break
                    if k in ("eol", "arrow"):
                        raise _LineError(lp_col, "unbalanced parentheses: '(' is never closed")
                    raise _LineError(c, f"expected ',' or ')' after argument, found '{t}'")
        elif self.peek()[0] == "rp":
            raise _LineError(self.peek()[2], "unbalanced parentheses: ')' without a matching '('")
        return Literal(pred, tuple(args), neg), start

    def _lit_with_var_col(self, what: str) -> tuple[Literal, int]:
        lit, col = self.literal(what)
        self.all_arg_cols.append(self.arg_cols)
        for a, c in zip(lit.args, self.arg_cols, strict=True):
            if a.startswith("?"):
                return lit, c  # column of the first variable, for "unbound" and "fact" errors
        return lit, col

    def literal_list(self, stop: tuple[str, ...], what: str) -> list[tuple[Literal, int]]:
        """Comma-separated literals up to a token of a kind in ``stop`` (not consumed)."""
        out = [self._lit_with_var_col(what)]
        while True:
            k, t, c = self.peek()
            if k in stop:
                return out
            if k == "comma":
                self.take()
                out.append(self._lit_with_var_col(what))
                continue
            if k in ("name", "neg"):
                self.warnings.append((c, "missing ',' between two literals (read as two literals)"))
                out.append(self._lit_with_var_col(what))
                continue
            if k == "eol":
                raise _LineError(
                    c,
                    "expected '=>', '->' or '~>': a line is a rule, a fact (>> p), "
                    "a superiority (r1 > r2) or an @include",
                )
            if k == "rp":
                raise _LineError(c, "unbalanced parentheses: ')' without a matching '('")
            raise _LineError(c, f"unexpected '{t}'")


class _FileReader:
    """Reads files and their includes into one ParsedTheory."""

    def __init__(self, result: ParsedTheory):
        self.res = result
        self.stack: list[Path] = []
        self.seen: set[Path] = set()

    # -- files ---------------------------------------------------------------------------------

    def read_path(self, path: Path, display: str, where: tuple[str, int, int] | None) -> None:
        try:
            resolved = path.resolve()
        except OSError:
            resolved = path
        if resolved in self.stack:
            cycle = " -> ".join(p.name for p in self.stack[self.stack.index(resolved) :])
            self._error_at(where, display, f"include cycle: {cycle} -> {path.name}")
            return
        if resolved in self.seen:
            return  # a file included twice (not in a cycle) is read once
        try:
            raw = path.read_bytes()
        except OSError as exc:
            self._error_at(where, display, f"cannot read '{display}': {exc.strerror or exc}")
            return
        try:
            text = decode_utf8(raw, display)
        except TheoryError as err:
            self.res.errors.extend(err.diagnostics)  # at the bad byte, in the included file
            if where is not None:
                self._error_at(where, display, f"cannot read '{display}': not UTF-8 text")
            return
        self.seen.add(resolved)
        self.stack.append(resolved)
        self.read_text(text, display, path.parent)
        self.stack.pop()

    def _error_at(self, where: tuple[str, int, int] | None, display: str, msg: str) -> None:
        f, line, col = where if where else (display, 1, 1)
        self.res.errors.append(Diagnostic(f, line, col, msg))

    # -- lines ---------------------------------------------------------------------------------

    def read_text(self, text: str, filename: str, base_dir: Path | None) -> None:
        res = self.res
        file_index = len(res.files)
        res.files.append(filename)
        ground_append = res.ground.append
        rule_match = _RULE_RE.match
        lit_findall = _LIT_RE.findall
        for lineno, raw in enumerate(text.splitlines(), 1):
            h = raw.find("#")
            line = raw if h < 0 else raw[:h]
            if not line or line.isspace():
                continue
            m = rule_match(line)
            if m is not None and "?" not in line:
                label, body, arrow, head = m.groups()
                kind = ARROWS[arrow]
                if not body:
                    body_t = ()
                elif "," not in body:
                    body_t = (_canon(body),)
                elif "(" not in body:  # propositional: split and strip (canonical unless "- p")
                    body_t = tuple([x.strip() for x in body.split(",")])
                    if "- " in body or "\t" in body:
                        body_t = tuple([_canon(b) for b in body_t])
                else:
                    body_t = tuple([_canon(b) for b in lit_findall(body)])
                ground_append((label, kind, _canon(head), body_t, file_index, lineno))
                continue
            if m is not None and m.group(2):  # a template with a body: fast unless it warns
                label, body, arrow, head = m.groups()
                body_l = tuple(literal_from_canonical(_canon(b)) for b in lit_findall(body))
                head_l = literal_from_canonical(_canon(head))
                bound = {a for b in body_l for a in b.args if a[0] == "?"}
                if all(a in bound for a in head_l.args if a[0] == "?"):
                    res.templates.append(
                        RuleRecord(label, ARROWS[arrow], head_l, body_l, filename, lineno)
                    )
                    continue
            m = _SUP_RE.match(line) if m is None else None
            if m is not None:
                res.superiority.append(
                    (m.group(1), m.group(2), file_index, lineno, m.start(1) + 1, m.start(2) + 1)
                )
                continue
            m = _FACT_RE.match(line) if "?" not in line else None
            if m is not None:
                ground_append((None, STRICT, _canon(m.group(1)), (), file_index, lineno))
                continue
            self._slow_line(line, filename, file_index, lineno, base_dir)

    def _slow_line(
        self, line: str, filename: str, file_index: int, lineno: int, base_dir: Path | None
    ) -> None:
        res = self.res
        try:
            toks = _tokenize(line)
            if not toks:
                return
            p = _LineParser(toks, len(line.rstrip()))
            first = toks[0]
            if first[0] == "at":
                self._include(p, filename, lineno, base_dir)
            elif any(t[0] == "gt" for t in toks) and not any(t[0] == "arrow" for t in toks):
                self._superiority(p, file_index, lineno)
            else:
                self._rule(p, filename, file_index, lineno)
            for col, msg in p.warnings:
                res.warnings.append(Diagnostic(filename, lineno, col, msg, "warning"))
        except _LineError as err:
            res.errors.append(Diagnostic(filename, lineno, err.col, err.message))

    def _include(self, p: _LineParser, filename: str, lineno: int, base_dir: Path | None) -> None:
        _, word, col = p.take()
        if word != "@include":
            raise _LineError(col, f"unknown directive '{word}' (the only one is @include)")
        k, t, c = p.take()
        if k != "str" or len(t) < 2 or not t.endswith('"'):
            raise _LineError(c, '@include needs a quoted relative path: @include "file.dfl"')
        if p.peek()[0] != "eol":
            raise _LineError(p.peek()[2], "unexpected text after the @include path")
        rel = t[1:-1]
        base = base_dir if base_dir is not None else Path.cwd()
        target = base / rel
        display = str(Path(filename).parent / rel) if filename else rel
        self.read_path(target, display, (filename, lineno, c))

    def _superiority(self, p: _LineParser, file_index: int, lineno: int) -> None:
        names: list[tuple[str, int]] = []
        while True:
            k, t, c = p.take()
            if k != "name":
                raise _LineError(c, "superiority needs rule labels: r1 > r2")
            names.append((t, c))
            k, t, c = p.take()
            if k == "eol":
                break
            if k != "gt":
                raise _LineError(c, f"unexpected '{t}' in a superiority line")
        if len(names) < 2:
            raise _LineError(names[0][1], "superiority needs two labels: r1 > r2")
        for (a, ca), (b, cb) in zip(names, names[1:], strict=False):
            self.res.superiority.append((a, b, file_index, lineno, ca, cb))

    def _rule(self, p: _LineParser, filename: str, file_index: int, lineno: int) -> None:
        label: str | None = None
        if p.peek(1)[0] == "colon":
            k, t, c = p.take()
            if k != "name":
                raise _LineError(c, f"a label must be a word, not '{t}'")
            label = t
            p.take()
        fact_form = False
        if p.peek()[0] == "arrow" and p.peek()[1] == ">>":
            p.take()
            fact_form = True
            body: list[tuple[Literal, int]] = []
            kind = STRICT
        else:
            body = [] if p.peek()[0] == "arrow" else p.literal_list(("arrow",), "a body literal")
            k, t, c = p.take()
            if k != "arrow":
                if k == "eol":
                    raise _LineError(
                        c,
                        "expected '=>', '->' or '~>': a line is a rule, a fact (>> p), "
                        "a superiority (r1 > r2) or an @include",
                    )
                raise _LineError(c, f"unexpected '{t}'")
            if t == ">>":
                raise _LineError(c, "'>>' starts a fact line; a rule arrow is '=>', '->' or '~>'")
            kind = ARROWS[t]
        p.all_arg_cols = []
        heads = p.literal_list(("eol",), "a head literal")
        p.head_cols = dict(enumerate(p.all_arg_cols))
        if len(heads) > 1:
            p.warnings.append(
                (heads[1][1], f"{len(heads)} head literals: read as {len(heads)} rules, one each")
            )
        is_fact = not body and (fact_form or label is None)
        body_lits = tuple(b for b, _ in body)
        for n, (head, hcol) in enumerate(heads):
            head_vars = head.variables
            if is_fact and head_vars:
                raise _LineError(hcol, f"a fact cannot have a variable ('{head_vars[0]}')")
            lab = label if n == 0 or label is None else f"{label}@h{n + 1}"
            bound = {v for b in body_lits for v in b.variables}
            unbound = [v for v in head_vars if v not in bound]
            if unbound:
                vcol = hcol
                for a, c in zip(head.args, p.head_cols.get(n, ()), strict=False):
                    if a == unbound[0]:
                        vcol = c
                p.warnings.append(
                    (vcol, f"head variable '{unbound[0]}' is not bound in the body: rule skipped")
                )
                if label is not None:
                    self.res.skipped_labels.add(label)
                continue
            if head_vars or any(b.variables for b in body_lits):
                self.res.templates.append(RuleRecord(lab, kind, head, body_lits, filename, lineno))
            else:
                self.res.ground.append(
                    (lab, kind, str(head), tuple(str(b) for b in body_lits), file_index, lineno)
                )


def parse_sources(
    sources: list[tuple[str, str | None, Path | None]],
) -> ParsedTheory:
    """Read (filename, text or None to read the file, base_dir) sources into one ParsedTheory."""
    res = ParsedTheory()
    reader = _FileReader(res)
    for filename, text, base_dir in sources:
        if text is None:
            reader.read_path(Path(filename), filename, None)
        else:
            reader.read_text(text, filename, base_dir)
    return res


def parse_literal(text: str, allow_variables: bool = False) -> Literal:
    """Parse one literal (``p(a,b)``, ``-p``, ``p()``); TheoryError on anything else.

    Variables are refused unless ``allow_variables`` (pattern queries use them).
    """
    if not isinstance(text, str):
        raise TheoryError([Diagnostic("<literal>", 1, 1, f"a literal must be text, not {text!r}")])
    try:
        toks = _tokenize(text)
        p = _LineParser(toks, len(text.rstrip()))
        lit, _ = p.literal("a literal")
        k, t, c = p.peek()
        if k != "eol":
            raise _LineError(c, f"unexpected '{t}' after the literal")
        if not allow_variables and lit.variables:
            raise _LineError(
                text.find("?") + 1, f"a fact cannot have a variable ('{lit.variables[0]}')"
            )
        return lit
    except _LineError as err:
        raise TheoryError([Diagnostic("<literal>", 1, err.col, err.message)]) from None

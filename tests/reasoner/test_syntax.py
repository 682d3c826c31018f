"""Parser: accepted forms, every error kind with file:line:col, all errors reported, includes."""

from __future__ import annotations

from pathlib import Path

import pytest

from reasoner import Literal, TheoryError, load_theory, parse_literal, parse_theory_text
from reasoner.syntax import LABEL, _LineParser, _tokenize, parse_sources


def errors_of(src: str) -> list[str]:
    with pytest.raises(TheoryError) as exc:
        parse_theory_text(src, "bad.dfl")
    return [str(d) for d in exc.value.diagnostics]


AUTHORS_STYLE = """\
# comment line
p_0: canContain(?x,?l), Thing(?l) => Container(?x)
r_1: Container(?x),  Thing(?l), contains(?x, ?l) => canPour(?x, ?l)   # trailing comment
18b: canPourTo(?src, ?dest), -isTilted(?src) => P_increaseTilting(?src)
25a: SourceRole(?s), poursTo(?s,?d), almostGoalReached(?d), -goalReached(?d) => P_decrease(?s)
2: canPourTo(?src, ?dest) => -P_decreaseTilting(?src)
25a > 2
r2: canContain(?x, ?l) => hasDisp(?x, Containment)
a0 => b0()
r: => a0()
  s :  a0 ,  - b0  ~>  c0
-> p(a)
=> -p(b)
>> -q(c, d)
-> -r
x1: a0 -> b0
"""


def test_authors_and_spindle_forms_parse():
    t = parse_theory_text(AUTHORS_STYLE, "authors.dfl")
    assert t.warnings == []
    assert t.rule_count == 14
    res = t.reason(["canContain(cup,water)", "Thing(water)", "contains(cup,water)"])
    assert res.tags("canPour(cup,water)") == {"-D", "+d"}
    assert res.tags("hasDisp(cup,Containment)") == {"-D", "+d"}
    # 0-ary `a0` and `a0()` are one literal, canonical `a0`
    assert res.tags("a0") == {"-D", "+d"} and res.tags("a0()") == {"-D", "+d"}
    assert res.tags("-q(c,d)") == {"+D", "+d"}
    assert res.tags("-p(b)") == {"-D", "+d"}


def test_fast_and_slow_paths_build_the_same_rules():
    lines = [ln for ln in AUTHORS_STYLE.splitlines() if "?" not in ln and ln.strip()]
    src = "\n".join(lines) + "\n"
    fast = parse_sources([("f.dfl", src, None)])
    # force every line down the slow path by appending a harmless comment-free variant
    slow = parse_sources([("f.dfl", src.replace(" => ", " =>  ").replace(",", " ,"), None)])
    assert [g[:4] for g in fast.ground] == [g[:4] for g in slow.ground]
    from reasoner.syntax import ParsedTheory, _FileReader

    res = ParsedTheory()
    reader = _FileReader(res)
    res.files.append("f.dfl")
    for n, line in enumerate(src.splitlines(), 1):
        if line.strip() and not line.lstrip().startswith("#") and ">" in line and ":" in line:
            reader._slow_line(line, "f.dfl", 0, n, None)
    assert res.errors == []
    fast_labelled = [g[:4] for g in fast.ground if g[LABEL] is not None and g[LABEL] != "25a"]
    assert [g[:4] for g in res.ground] == fast_labelled


@pytest.mark.parametrize(
    ("line", "col", "words"),
    [
        ("r1: p(a => q", 6, "unbalanced parentheses"),
        ("r1: p(a)) => q", 9, "unbalanced parentheses"),
        ("r1: p -=> q", 7, "unknown arrow"),
        ("r1: p <= q", 7, "unknown arrow"),
        ("r1: p ==> q", 7, "unknown arrow"),
        (">> p(?x)", 6, "fact cannot have a variable"),
        ("-> p(a, ?y)", 9, "fact cannot have a variable"),
        ("r1: a, , b => c", 8, "empty literal"),
        ("r1: a =>", 9, "empty literal"),
        ("r1: p(a,) => q", 9, "empty argument"),
        ("r1: a b c", 10, "expected '=>'"),
        ('@import "x.dfl"', 1, "unknown directive"),
    ],
)
def test_each_error_kind_has_its_place(line, col, words):
    errs = errors_of(f"# first line\n{line}\n")
    assert len(errs) == 1, errs
    assert errs[0].startswith(f"bad.dfl:2:{col}: "), errs
    assert words in errs[0]


def test_superiority_naming_an_unknown_label():
    errs = errors_of("r1: => p\nr2: => -p\nr1 > r3\n")
    assert errs == ["bad.dfl:3:6: superiority names an unknown label 'r3'"]


def test_all_errors_are_reported_not_only_the_first():
    src = "r1: p(a => q\nok: a => b\nr2: a -=> b\n>> p(?x)\nok > nope\n"
    errs = errors_of(src)
    assert [e.split(": ")[0] for e in errs] == [
        "bad.dfl:1:6",
        "bad.dfl:3:7",
        "bad.dfl:4:6",
        "bad.dfl:5:6",
    ]


def test_warnings_load_and_strict_refuses():
    src = (
        "4: a => b\n"
        "4: c => d\n"
        "9: x(?s) => y(?s, ?d)\n"
        "7: p(?a) q(?a) => r(?a)\n"
        "4 > 8\n"
        "8: => -b\n"
        "8: => -d\n"
    )
    t = parse_theory_text(src, "w.dfl")
    msgs = [str(w) for w in t.warnings]
    assert any(m.startswith("w.dfl:2:1: duplicate label '4'") for m in msgs), msgs
    assert any("w.dfl:3:" in m and "'?d' is not bound" in m for m in msgs), msgs
    assert any("w.dfl:4:" in m and "missing ','" in m for m in msgs), msgs
    # both rules labelled 4 are kept; the superiority naming 4 applies to both
    res = t.reason(["a", "c"])
    assert res.tags("b") == {"-D", "+d"} and res.tags("d") == {"-D", "+d"}
    assert res.tags("-b") == {"-D", "-d"} and res.tags("-d") == {"-D", "-d"}
    assert len(res.concl.heads) == 6  # 4, 4@2, 8, 8@2, two facts; 7 has no instance, 9 skipped
    with pytest.raises(TheoryError) as exc:
        parse_theory_text(src, "w.dfl", strict=True)
    assert len(exc.value.diagnostics) == len(msgs)


def test_include_relative_to_the_including_file_and_cycles_refused(tmp_path: Path):
    (tmp_path / "sub").mkdir()
    (tmp_path / "main.dfl").write_text('@include "sub/rules.dfl"\n>> a\n')
    (tmp_path / "sub" / "rules.dfl").write_text('@include "facts.dfl"\nr: a, b => c\n')
    (tmp_path / "sub" / "facts.dfl").write_text(">> b\n")
    t = load_theory([tmp_path / "main.dfl"])
    assert len(t.files) == 3
    assert t.reason([]).tags("c") == {"-D", "+d"}
    (tmp_path / "sub" / "facts.dfl").write_text('@include "../main.dfl"\n')
    with pytest.raises(TheoryError) as exc:
        load_theory([tmp_path / "main.dfl"])
    (d,) = exc.value.diagnostics
    assert "include cycle" in d.message and d.line == 1 and d.col == 10
    (tmp_path / "sub" / "facts.dfl").write_text('@include "missing.dfl"\n')
    with pytest.raises(TheoryError) as exc:
        load_theory([tmp_path / "main.dfl"])
    assert "cannot read" in exc.value.diagnostics[0].message


def test_parse_theory_text_resolves_includes_from_base_dir(tmp_path: Path):
    (tmp_path / "shared.dfl").write_text(">> a\n")
    t = parse_theory_text('@include "shared.dfl"\nr: a => b\n', "pour.dfl", base_dir=tmp_path)
    assert t.reason([]).tags("b") == {"-D", "+d"}


def test_parse_literal():
    assert parse_literal(" - near( cup , bowl ) ") == Literal("near", ("cup", "bowl"), True)
    assert str(parse_literal("a0()")) == "a0"
    for bad in ("p(a", "p(?x)", "", "p(a) q", "--p", "p(a,)"):
        with pytest.raises(TheoryError):
            parse_literal(bad)
    assert parse_literal("p(?x)", allow_variables=True).variables == ("?x",)


def test_tokenizer_splits_arrow_and_negated_head():
    kinds = [k for k, _, _ in _tokenize("r: a =>-b")]
    assert kinds == ["name", "colon", "name", "arrow", "neg", "name"]
    p = _LineParser(_tokenize("p(a, ?y)"), 8)
    lit, col = p.literal("x")
    assert lit.args == ("a", "?y") and col == 1


def test_superiority_naming_a_skipped_rule_loads():
    src = "18: a => p(k)\n18o: h(?s) => q(?s), r(?s, ?d)\n18o > 18\n"
    t = parse_theory_text(src, "authors.dfl")
    msgs = [str(w) for w in t.warnings]
    assert any("2 head literals" in m for m in msgs)
    assert any("'?d' is not bound" in m for m in msgs)
    res = t.reason(["h(cup)", "a"])
    assert res.tags("q(cup)") == {"-D", "+d"}  # the first head of the split rule is kept


def test_superiority_cycle_warns_at_the_closing_line():
    t = parse_theory_text("a: => p\nb: => -p\na > b\nb > a\n", "cyc.dfl")
    (w,) = t.warnings
    assert str(w) == "cyc.dfl:4:1: superiority has a cycle: a > b > a"


def test_superiority_cycle_reached_from_outside_it_and_a_self_loop():
    src = "a: => p\nb: => -p\nc: => p\nd: => -p\nd > b\na > b\nb > c\nc > a\n"
    (w,) = parse_theory_text(src, "cyc.dfl").warnings
    assert str(w) == "cyc.dfl:6:1: superiority has a cycle: b > c > a > b"
    (w,) = parse_theory_text("a: => p\nb: => -p\na > b\nb > b\n", "cyc.dfl").warnings
    assert str(w) == "cyc.dfl:4:1: superiority has a cycle: b > b"


def test_not_utf8_names_line_column_and_byte():
    from reasoner.syntax import check_text, decode_utf8

    assert decode_utf8("r: => é\n".encode(), "t.dfl") == "r: => é\n"
    for raw, line, col, byte in [
        (b"\xff", 1, 1, "0xff"),
        (b"a\nb\n\x00\xc3(", 3, 2, "0xc3"),  # a lead byte without its continuation
        (b"\xc3\xa9\xc3\xa9x\x80", 1, 4, "0x80"),  # columns count characters, not bytes
    ]:
        with pytest.raises(TheoryError) as exc:
            decode_utf8(raw, "t.dfl")
        (d,) = exc.value.diagnostics
        assert (d.file, d.line, d.col) == ("t.dfl", line, col) and f"byte {byte}" in d.message
    with pytest.raises(TheoryError) as exc:
        check_text("r: => a\nr2: => b\ud800\n", "t.dfl")
    (d,) = exc.value.diagnostics
    assert (d.line, d.col) == (2, 9) and "U+D800" in d.message
    check_text("r: => é\n", "t.dfl")


SILKIE_STYLE = """\
# facts in the style of silkie's examples: WordNet-style constants with ':' and '.', and '-'
-> isA(plasticCup, dfl:plastic_cup.n.wn.artifact)
-> isA(gasStove, dfl:gas_oven.n.wn.artifact..domestic)
-> hasConstituent(dfl:plastic_cup.n.wn.artifact, dfl:plastic.n.wn.substance)
-> near(cup-1, bowl-2)
r1: isA(?x, ?t), hasConstituent(?t, dfl:plastic.n.wn.substance) => meltable(?x)
r2:isA(?x, dfl:gas_oven.n.wn.artifact..domestic) => hot(?x)
r3 : near(?a, ?b) => -far(?a,?b)
"""


def test_constants_with_colons_dots_and_hyphens_inside_read_as_silkie_writes_them():
    """Before: `expected ',' or ')' after argument, found ':'` on silkie's own examples."""
    from reasoner import parse_theory_text

    theory = parse_theory_text(SILKIE_STYLE, "silkie.dfl")
    plus = set(theory.reason().to_json()["+d"])
    assert {"meltable(plasticCup)", "hot(gasStove)", "-far(cup-1,bowl-2)"} <= plus
    assert "isA(gasStove,dfl:gas_oven.n.wn.artifact..domestic)" in plus
    # every such line takes the fast path (one regular expression; an ungrouped alternation in
    # the argument pattern once sent them all down the slow one, some backtracking for minutes)
    from reasoner.syntax import _RULE_RE

    lines = [ln for ln in SILKIE_STYLE.splitlines() if ln and not ln.startswith("#")]
    assert all(_RULE_RE.match(ln) for ln in lines), [ln for ln in lines if not _RULE_RE.match(ln)]
    assert _RULE_RE.match("-> patientFor(dfl:saucepot.n.wn.artifact, dfl:hold.v.wn.contact)")
    # the slow path (a line with an error elsewhere goes through it) reads them the same
    from reasoner.syntax import _tokenize

    toks = _tokenize("r1: p(dfl:a.n, x-1) => -q(dfl:a.n)")
    assert [t for k, t, _ in toks if k == "name"] == ["r1", "p", "dfl:a.n", "x-1", "q", "dfl:a.n"]
    assert [k for k, _, _ in toks][:2] == ["name", "colon"]  # the label's colon stays one


@pytest.mark.parametrize(
    ("line", "col"),
    [("-> isA(a, dfl:)", 14), ("-> isA(a, :x)", 11), ("-> isA(a, x-)", 12), ("-> p(?x:y)", 8)],
)
def test_a_colon_or_hyphen_at_either_end_of_a_constant_is_still_an_error(line, col):
    errs = errors_of(f"{line}\n")
    assert len(errs) == 1 and errs[0].startswith(f"bad.dfl:1:{col}: "), errs

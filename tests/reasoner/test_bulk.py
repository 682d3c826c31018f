"""The compiled bulk path of ``kbs reason --json`` (``reasoner/bulk.py``) against the Python path:
the same JSON, byte for byte but the timings, on random ground theories in all eight variants and
on the benchmark families; every case it declines gives the Python path's output and
diagnostics; and through the real CLI on both engines.
"""

from __future__ import annotations

import io
import itertools
import json
import random
import re
import subprocess
import sys
from pathlib import Path

import pytest

from kbs import cli
from reasoner import Options, bulk, load_theory, parse_literal
from reasoner.bench import FAMILIES, _child, family_lines
from reasoner.native import available

pytestmark = pytest.mark.skipif(
    not available(), reason="the compiled core (kbs_native) is not built here: no bulk path"
)

VARIANTS = list(itertools.product(("blocking", "propagating"), (True, False), (True, False)))
TIMINGS = re.compile(r'"(parse_ms|ground_ms|infer_ms)": [0-9.e+-]+')


def masked(text: str) -> str:
    """The JSON text with the three timings set to 0 (everything else must be equal)."""
    return TIMINGS.sub(r'"\1": 0', text)


def options(ambiguity: str, team_defeat: bool, well_founded: bool) -> Options:
    return Options(ambiguity, team_defeat, well_founded, engine="native")


def python_json(paths: list[str], opts: Options, facts: list[str] = ()) -> str:
    """What the Python path writes: load_theory, reason, to_json, write_json."""
    res = load_theory(paths).reason(list(facts), options=opts)
    fh = io.StringIO()
    res.write_json(res.to_json(), fh)
    return fh.getvalue()


def bulk_json(paths: list[str], opts: Options, facts: list[str] = ()) -> str:
    """What the bulk path writes; fails the test if it declines."""
    fh = io.StringIO()
    out = bulk.reason_json(paths, opts, [str(parse_literal(f)) for f in facts], fh)
    assert isinstance(out, bulk.BulkTheory), f"the bulk path declined: {out}"
    return fh.getvalue()


# ---- random ground theories ---------------------------------------------------------------------

PREDS = ["p", "q", "P_go", "Q_look", "18b", "_x", "Ab9"]
CONSTS = ["a", "b1", "x-1", "dfl:cup.n.wn.artifact", "1.5", "c_d", "p.q", "y:z-2"]


def literal(rng: random.Random) -> str:
    """A literal as a person might write it: optional negation, spaces, `p()`, constants."""
    pred = rng.choice(PREDS)
    arity = rng.choice([0, 0, 1, 2])
    if arity == 0:
        text = pred + rng.choice(["", "", "()", " ( )", "(\t)"])
    else:
        sep = rng.choice([",", ", ", " , ", "\t,"])
        inner = sep.join(rng.choice(CONSTS) for _ in range(arity))
        text = pred + rng.choice(["", " "]) + "(" + rng.choice(["", " "]) + inner
        text += rng.choice(["", " "]) + ")"
    if rng.random() < 0.35:
        text = rng.choice(["-", "-", "- ", "-\t"]) + text
    return text


def theory_lines(rng: random.Random, n: int) -> list[str]:
    """Rules (labelled or not, all three arrows), facts (`>>`, `->`), comments, blank lines and
    superiority from earlier to later labels only (so never a cycle)."""
    lines: list[str] = []
    labels: list[str] = []
    for i in range(n):
        roll = rng.random()
        comment = rng.choice(["", "", "  # a comment", "\t#x > y ? @include"])
        if roll < 0.15:
            lines.append(rng.choice([">> ", ">>", "  >>  ", "-> ", "->"]) + literal(rng) + comment)
            continue
        if roll < 0.2:
            lines.append(rng.choice(["", "   ", "\t", "# only a comment"]))
            continue
        label = ""
        if rng.random() < 0.8:
            name = rng.choice(["r", "18b", "t.", "_"]) + str(i)
            labels.append(name)
            label = name + rng.choice([":", " :", ":", "\t:"]) + rng.choice(["", " "])
        body = [literal(rng) for _ in range(rng.choice([0, 1, 1, 2, 3]))]
        sep = rng.choice([", ", ",", " , "])
        arrow = rng.choice(["->", "=>", "=>", "=>", "~>"])
        space = rng.choice([" ", "", "\t"])
        head = literal(rng)
        lead = rng.choice(["", " "])
        lines.append(f"{lead}{label}{sep.join(body)}{space}{arrow}{space}{head}")
        lines[-1] += comment
    for _ in range(len(labels) // 2):
        a, b = sorted(rng.sample(range(len(labels)), 2)) if len(labels) > 1 else (0, 0)
        if a != b:
            gt = rng.choice([" > ", ">", "  >\t"])
            lines.append(f"{labels[a]}{gt}{labels[b]}")
    rng.shuffle(lines)
    return lines


def write_theory(tmp: Path, rng: random.Random, name: str) -> list[str]:
    """One or two files of a random theory, LF or CRLF line ends."""
    lines = theory_lines(rng, rng.randint(0, 30))
    files = [lines] if rng.random() < 0.7 else [lines[: len(lines) // 2], lines[len(lines) // 2 :]]
    paths = []
    for k, part in enumerate(files):
        p = tmp / f"{name}_{k}.dfl"
        end = "\r\n" if rng.random() < 0.2 else "\n"
        p.write_bytes((end.join(part) + (end if rng.random() < 0.8 else "")).encode())
        paths.append(str(p))
    return paths


@pytest.mark.parametrize("seed", range(40))
def test_random_ground_theories_give_the_python_paths_json_in_every_variant(tmp_path, seed):
    rng = random.Random(seed)
    paths = write_theory(tmp_path, rng, f"t{seed}")
    facts = [str(literal(rng)).replace(" ", "") for _ in range(rng.choice([0, 0, 1, 3]))]
    facts = [f for f in facts if "\t" not in f]
    for variant in VARIANTS:
        opts = options(*variant)
        assert masked(bulk_json(paths, opts, facts)) == masked(python_json(paths, opts, facts))


def test_superiority_between_complementary_heads_decides(tmp_path):
    """A superiority that matters, and one between non-complementary heads that Theory drops."""
    t = tmp_path / "sup.dfl"
    t.write_text(">> q\n>> s\nr1: q => p\nr2: s => -p\nr3: q => x\nr1 > r2\nr3 > r2\n")
    for variant in VARIANTS:
        opts = options(*variant)
        out = bulk_json([str(t)], opts)
        assert masked(out) == masked(python_json([str(t)], opts))
        assert "p" in json.loads(out)["+d"]


def test_files_read_in_pieces_read_alike(tmp_path):
    """The core reads a file a piece at a time (256 KB): lines, CRLF ends, comments and a last
    line without its end are the same whatever the piece size, even a byte."""
    import kbs_native

    for seed in range(8):
        rng = random.Random(100 + seed)
        paths = write_theory(tmp_path, rng, f"c{seed}")
        outs = set()
        for chunk in (0, 1, 2, 3, 7, 64):
            theory, why = kbs_native.bulk_load(paths, chunk)
            assert theory is not None, why
            theory.reason([], True, True, True, 0)
            outs.add(masked(theory.write_json(None).decode()))
        assert len(outs) == 1
    bad = tmp_path / "cr.dfl"
    for text in (b"r1: => a\r", b"r1: => a\rr2: => b\n", b"r1: => a\r\nr2: => \xc3\xa9\n"):
        bad.write_bytes(text)
        for chunk in (0, 1, 2, 9):
            assert kbs_native.bulk_load([str(bad)], chunk)[0] is None


@pytest.mark.parametrize("family", FAMILIES)
def test_the_benchmark_families_give_the_python_paths_json(tmp_path, family):
    path = tmp_path / f"{family}.dfl"
    path.write_text("\n".join(family_lines(family, 2000)) + "\n")
    for variant in VARIANTS:
        opts = options(*variant)
        assert masked(bulk_json([str(path)], opts)) == masked(python_json([str(path)], opts))


def test_the_bench_child_measures_the_bulk_path(tmp_path):
    path = tmp_path / "chain.dfl"
    path.write_text("\n".join(family_lines("chain", 500)) + "\n")
    out = tmp_path / "out.json"
    fig = _child(str(path), "blocking", str(out), "native")
    assert fig["intake"] == "bulk" and fig["lines"] == 501 and fig["plus_d"] == 501
    opts = Options("blocking", engine="native")
    assert masked(out.read_text()) == masked(python_json([str(path)], opts))
    assert _child(str(path), "blocking", None, "python")["intake"] == "python"


def test_empty_and_comment_only_files(tmp_path):
    for text in ["", "\n\n", "# nothing\n   \n\t# more\n"]:
        t = tmp_path / "e.dfl"
        t.write_text(text)
        opts = options("blocking", True, True)
        assert masked(bulk_json([str(t)], opts)) == masked(python_json([str(t)], opts))


TOKENS = [
    "a", "p", "P_x", "18b", "r1", "(", ")", ",", " ", " ", "\t", "-", ":", ">", "=>", "->", "~>",
    ">>", ".", "x-1", "d:c.n", "#", "?x", "()", "@include", '"f"', "=", "~", "b.c", "_",
]  # fmt: skip


@pytest.mark.parametrize("seed", range(4))
def test_a_line_the_bulk_path_reads_is_read_alike_by_python(tmp_path, seed):
    """Random token soup and well-formed lines with a few characters changed: whatever the bulk
    path accepts, Python reads without a diagnostic and to the same JSON (the rest it must
    decline: Python errs, warns, or reads it otherwise)."""
    from reasoner import TheoryError

    rng = random.Random(seed)
    opts = options("propagating", True, True)
    accepted = 0
    for k in range(200):
        if k % 2:
            line = "".join(rng.choice(TOKENS) for _ in range(rng.randint(1, 9)))
        else:  # a well-formed line, one to three characters changed
            line = rng.choice(theory_lines(rng, 3) or ["r: a => b"])
            for _ in range(rng.randint(1, 3)):
                i = rng.randrange(len(line) + 1)
                c = rng.choice(" \t-:(),.>=~?#_a1")
                line = rng.choice([line[:i] + c + line[i + 1 :], line[:i] + c + line[i:]])
                line = rng.choice([line, line[:i] + line[i + 1 :]])
        t = tmp_path / f"f{k}.dfl"
        t.write_text(f"{line}\nr0: a => P_a\n")
        fh = io.StringIO()
        out = bulk.reason_json([str(t)], opts, [], fh)
        if isinstance(out, str):
            continue
        accepted += 1
        try:
            theory = load_theory([str(t)])
        except TheoryError as err:
            pytest.fail(f"bulk read {line!r}, Python refuses it: {err}")
        assert theory.warnings == [], line
        assert masked(fh.getvalue()) == masked(python_json([str(t)], opts)), line
    assert accepted > 30, accepted


# ---- what the bulk path declines: the Python path's answer -----------------------------------

DECLINED = {
    "template": ("r1: p(?x) => q(?x)\n>> p(a)\n", "fast grammar"),
    "include": ('@include "other.dfl"\nr1: => P_a\n', "fast grammar"),
    "several heads": ("r1: a => b, c\n>> a\n", "fast grammar"),
    "chained superiority": ("r1: => a\nr2: => -a\nr3: => -a\nr1 > r2 > r3\n", "fast grammar"),
    "syntax error": ("r1: a => \nr2: b => (c\n", "fast grammar"),
    "missing comma": ("r1: a b => c\n>> a\n", "fast grammar"),
    "variable in a fact": (">> p(?x)\n", "fast grammar"),
    "unbound head variable": ("r1: p(a) => q(?x)\n", "fast grammar"),
    "non-ASCII literal": ("r1: => café\nr2: café => P_b\n", "not printable ASCII"),
    "non-ASCII comment": ("# é\nr1: => a\n", "not printable ASCII"),
    "duplicate label": ("r1: => a\nr1: => -a\nr2: => P_x\n", "duplicate label"),
    "unknown superiority label": ("r1: => a\nr1 > r9\n", "unknown label"),
    "superiority cycle": ("r1: => a\nr2: => -a\nr1 > r2\nr2 > r1\n", "cycle"),
    "superiority on itself": ("r1: => a\nr1 > r1\n", "cycle"),
    "lone carriage return": ("r1: => a\rr2: => b\n", "carriage return"),
    "form feed": ("r1: => a\x0cr2: => b\n", "not printable ASCII"),
    "not UTF-8": (b"r1: => P_a\nr2: => caf\xc3\xa9 \xe9t\xe9\n", "not printable ASCII"),
}


def run_cli(argv: list[str], capsys) -> tuple[int, str, str]:
    code = cli.main(argv)
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.mark.parametrize("case", sorted(DECLINED))
def test_what_the_bulk_path_declines_gets_the_python_paths_output_and_diagnostics(
    tmp_path, monkeypatch, capsys, case
):
    text, reason = DECLINED[case]
    (tmp_path / "other.dfl").write_text(">> a\nr9: a => P_b\n")
    t = tmp_path / "t.dfl"
    t.write_bytes(text if isinstance(text, bytes) else text.encode())
    why = bulk.load([str(t)])
    assert isinstance(why, str) and reason in why, why
    argv = ["reason", str(t), "--json", "--engine", "native"]
    got = run_cli(argv, capsys)
    monkeypatch.setattr(bulk, "load", lambda paths: "disabled by the test")
    want = run_cli(argv, capsys)
    assert (got[0], masked(got[1]), got[2]) == (want[0], masked(want[1]), want[2])


def test_a_file_given_twice_or_missing_is_the_python_paths(tmp_path, monkeypatch, capsys):
    t = tmp_path / "t.dfl"
    t.write_text("r1: => P_a\n")
    assert "twice" in bulk.load([str(t), str(tmp_path / "." / "t.dfl")])
    assert "cannot read" in bulk.load([str(tmp_path / "nope.dfl")])
    cases = [[str(t), str(t)], [str(tmp_path / "nope.dfl")]]
    got = [run_cli(["reason", *c, "--json"], capsys) for c in cases]
    monkeypatch.setattr(bulk, "load", lambda paths: "disabled by the test")
    want = [run_cli(["reason", *c, "--json"], capsys) for c in cases]
    assert [(g[0], masked(g[1]), g[2]) for g in got] == [(w[0], masked(w[1]), w[2]) for w in want]


# ---- through the command line -----------------------------------------------------------------


def test_the_cli_flags_the_bulk_path_takes(tmp_path, monkeypatch, capsys):
    """--fact, --goals, --strict, the "no P_ rule" warning and a bad fact: as the Python path."""
    t = tmp_path / "t.dfl"
    t.write_text("r1: a => b\nr2: b => -c\n")
    p = tmp_path / "p.dfl"
    p.write_text("g1: a, -c => P_go(x)\n")
    calls = [
        ["reason", str(t), "--json"],
        ["reason", str(t), "--json", "--fact", "a", "--fact", "c ( )", "--fact", "a"],
        ["reason", str(p), str(t), "--json", "--fact=-c", "--fact", "a", "--goals", "P_"],
        ["reason", str(p), "--json", "--strict", "--fact", "a"],
        ["reason", str(t), "--json", "--strict"],
        ["reason", str(t), "--json", "--fact", "p(?x)"],
        ["reason", str(t), "--json", "--ambiguity", "blocking", "--team-defeat", "off"],
        # a fact Python's Unicode \w reads: escaped and ordered as json.dumps and sorted() do
        ["reason", str(t), "--json", "--fact", "café(x)", "--fact", "z", "--fact", "b\u00e0"],
    ]
    used: list[object] = []
    real = bulk.load

    def spy(paths):
        out = real(paths)
        used.append(out)
        return out

    monkeypatch.setattr(bulk, "load", spy)
    got = [run_cli(c, capsys) for c in calls]
    assert all(isinstance(u, bulk.BulkTheory) for u in used) and len(used) == len(calls)
    monkeypatch.setattr(bulk, "load", lambda paths: "disabled by the test")
    want = [run_cli(c, capsys) for c in calls]
    assert [(g[0], masked(g[1]), g[2]) for g in got] == [(w[0], masked(w[1]), w[2]) for w in want]
    assert "no rule concludes a motion primitive" in got[0][2]
    assert json.loads(got[2][1])["perform"] == ["go(x)"]


def kbs_process(*args: str) -> subprocess.CompletedProcess:
    """The real CLI, as a user runs it (the JSON written straight to the pipe's descriptor)."""
    exe = Path(sys.executable).with_name("kbs")
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "kbs.cli"]
    return subprocess.run([*cmd, *args], capture_output=True, text=True, check=False, timeout=120)


def test_the_real_cli_on_both_engines(tmp_path):
    """`kbs reason F --json`: the bulk path (native) and the Python engine agree but for the
    timings and `stats.engine`; a declined file too."""
    t = tmp_path / "t.dfl"
    t.write_text("\n".join(family_lines("teams", 300)) + "\nr_p: a0 => P_pour(cup)\n")
    bad = tmp_path / "bad.dfl"
    bad.write_text("r1: p(?x) => P_go(?x)\n>> p(cup)\n")
    for path, facts in ((t, []), (t, ["--fact=-a0"]), (bad, [])):
        nat = kbs_process("reason", str(path), "--json", "--engine", "native", *facts)
        py = kbs_process("reason", str(path), "--json", "--engine", "python", *facts)
        assert nat.returncode == py.returncode == 0, nat.stderr + py.stderr
        assert nat.stderr == py.stderr
        assert masked(nat.stdout).replace('"engine": "native"', '"engine": "python"') == masked(
            py.stdout
        )
    out = json.loads(kbs_process("reason", str(t), "--json").stdout)
    assert out["perform"] == ["pour(cup)"] and out["stats"]["engine"] == "native"

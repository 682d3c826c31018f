"""`kbs reason` as a subprocess: --json shape, exit 2 on errors, --explain, --dot, --ask."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

THEORY = """\
r1: Container(?s), Container(?d), near(?s,?d), -isTilted(?s) => canPourTo(?s,?d)
r2: canPourTo(?s,?d) => P_increaseTilting(?s)
r3: canPourTo(?s,?d), isTilted(?s) => Q_poursTo(?s,?d)
r4: broken(?s), Container(?d) => -canPourTo(?s,?d)
r4 > r1
"""
FACTS = ">> Container(cup)\n>> Container(bowl)\n"


def kbs(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "kbs.cli", *args],
        capture_output=True,
        text=True,
        check=False,
        timeout=60,
    )


@pytest.fixture
def files(tmp_path: Path) -> tuple[str, str]:
    (tmp_path / "pour.dfl").write_text(THEORY)
    (tmp_path / "facts.dfl").write_text(FACTS)
    return str(tmp_path / "pour.dfl"), str(tmp_path / "facts.dfl")


def test_json_shape(files):
    p = kbs("reason", *files, "--fact", "near(cup,bowl)", "--fact=-isTilted(cup)", "--json")
    assert p.returncode == 0, p.stderr
    out = json.loads(p.stdout)
    assert set(out) == {"+D", "-D", "+d", "-d", "perform", "query", "stats"}
    assert out["perform"] == ["increaseTilting(cup)"]
    assert out["query"] == []
    assert "canPourTo(cup,bowl)" in out["+d"] and "-canPourTo(cup,bowl)" in out["-d"]
    assert "Container(cup)" in out["+D"]
    for key in ("+D", "-D", "+d", "-d"):
        assert out[key] == sorted(out[key])
    assert {"rules", "literals", "parse_ms", "ground_ms", "infer_ms"} <= set(out["stats"])


def test_variants_change_the_answer(tmp_path):
    path = tmp_path / "nixon.dfl"
    path.write_text(">> q\n>> r\nr1: q => p\nr2: r => -p\nr3: p => -h\nr4: => h\n")
    blocking = json.loads(kbs("reason", str(path), "--ambiguity", "blocking", "--json").stdout)
    prop = json.loads(kbs("reason", str(path), "--ambiguity", "propagating", "--json").stdout)
    assert "h" in blocking["+d"] and "h" in prop["-d"]
    for flag in ("--team-defeat", "--well-founded"):
        assert kbs("reason", str(path), flag, "off", "--json").returncode == 0


def test_theory_error_exit_2_stderr_only(tmp_path):
    path = tmp_path / "bad.dfl"
    path.write_text("r1: p(a => q\nr2: a -=> b\nr1 > r9\n")
    p = kbs("reason", str(path), "--json")
    assert p.returncode == 2
    assert p.stdout == ""
    lines = p.stderr.strip().splitlines()
    assert lines[0].startswith(f"{path}:1:6: ") and lines[1].startswith(f"{path}:2:7: ")
    assert len(lines) == 4  # and both labels of line 3 are unknown (r1 was refused)


def test_bad_fact_exit_2(files):
    p = kbs("reason", files[0], "--fact", "near(cup", "--json")
    assert p.returncode == 2 and p.stdout == "" and "unbalanced" in p.stderr


def test_strict_turns_warnings_into_errors(tmp_path):
    path = tmp_path / "w.dfl"
    path.write_text("4: a => b\n4: c => d\n")
    p = kbs("reason", str(path), "--json")
    assert p.returncode == 0 and "duplicate label" in p.stderr
    p = kbs("reason", str(path), "--strict", "--json")
    assert p.returncode == 2 and p.stdout == ""


def test_explain_dot_and_ask(files, tmp_path):
    dot = tmp_path / "proof.dot"
    p = kbs(
        "reason",
        *files,
        "--fact",
        "near(cup,bowl)",
        "--fact=-isTilted(cup)",
        "--explain",
        "P_increaseTilting(cup)",
        "--dot",
        str(dot),
        "--ask",
        "canPourTo(?s, ?d)",
        "--json",
    )
    assert p.returncode == 0, p.stderr
    out = json.loads(p.stdout)
    assert {
        "literal": "canPourTo(cup,bowl)",
        "bindings": {"?s": "cup", "?d": "bowl"},
        "tags": ["-D", "+d"],
    } in out["answers"]
    ex = out["explanation"][0]
    assert ex["literal"] == "P_increaseTilting(cup)" and ex["tags"] == ["-D", "+d"]
    kinds = {n["kind"] for n in ex["nodes"]}
    assert kinds == {"rule", "literal"}
    assert any(e["relation"] == "concludes" for e in ex["edges"])
    text = dot.read_text()
    assert text.startswith("digraph") and "shape=diamond" in text and "shape=box" in text
    p = kbs("reason", *files, "--fact", "near(cup,bowl)", "--explain", "canPourTo(cup,bowl)")
    assert p.returncode == 0 and "canPourTo(cup,bowl)" in p.stdout


def test_table_output_and_help(files):
    p = kbs(
        "reason",
        *files,
        "--fact",
        "near(cup,bowl)",
        "--fact=-isTilted(cup)",
        "--ask",
        "Container(?x)",
    )
    assert p.returncode == 0
    assert "perform: increaseTilting(cup)" in p.stdout
    assert "Container(bowl)  {?x=bowl}" in p.stdout
    h = kbs("reason", "--help")
    assert h.returncode == 0 and "--ambiguity" in h.stdout and "--well-founded" in h.stdout
    assert "reason" in kbs("--help").stdout


def test_missing_theory_file_exit_2(tmp_path):
    p = kbs("reason", str(tmp_path / "nope.dfl"), "--json")
    assert p.returncode == 2 and p.stdout == "" and "cannot read" in p.stderr


def test_non_utf8_theory_is_a_diagnostic_at_the_bad_byte_exit_2(tmp_path):
    """O6: a file that is not UTF-8 gave a traceback (exit 1); now file:line:col and exit 2."""
    bad = tmp_path / "bad.dfl"
    bad.write_bytes(b"r1: => P_a\nr2: => caf\xc3\xa9 \xe9t\xe9\n")
    p = kbs("reason", str(bad), "--json")
    assert p.returncode == 2 and p.stdout == "" and "Traceback" not in p.stderr
    assert p.stderr.splitlines()[0] == (
        f"{bad}:2:13: not UTF-8 text: byte 0xe9 cannot be decoded (save the file as UTF-8)"
    )
    main = tmp_path / "main.dfl"
    main.write_text('r0: => P_b\n@include "bad.dfl"\n')
    p = kbs("reason", str(main))
    assert p.returncode == 2 and "Traceback" not in p.stderr
    lines = p.stderr.splitlines()
    assert lines[0].startswith(f"{bad}:2:13: not UTF-8 text: byte 0xe9")
    assert lines[1] == f"{main}:2:10: cannot read '{bad}': not UTF-8 text"


def test_a_theory_without_primitive_rules_warns_and_strict_refuses(tmp_path):
    """O5: what the service refuses to serve (no rule concluding a P_ literal) is flagged here."""
    message = (
        "1:1: {}: no rule concludes a motion primitive (P_...): "
        "a served theory must be able to decide motion"
    )
    for text in ["", "# emptied\n", "r1: a => -P_stop\nr2: a ~> P_go\nr3: a => Q_x\n"]:
        t = tmp_path / "t.dfl"
        t.write_text(text)
        p = kbs("reason", str(t), "--fact", "a", "--json")
        assert p.returncode == 0 and json.loads(p.stdout)["perform"] == []
        assert p.stderr.splitlines() == [f"{t}:" + message.format("warning")]
        s = kbs("reason", str(t), "--strict")
        assert s.returncode == 2 and s.stdout == ""
        assert s.stderr.splitlines() == [f"{t}:" + message.format("error").replace(" error:", "")]
    t.write_text("r1: a => P_go\n")
    p = kbs("reason", str(t), "--strict", "--fact", "a", "--json")
    assert p.returncode == 0 and p.stderr == "" and json.loads(p.stdout)["perform"] == ["go"]


def test_goals_leave_out_what_no_goal_depends_on(files):
    args = ("reason", *files, "--fact", "near(cup,bowl)", "--fact=-isTilted(cup)", "--json")
    whole = json.loads(kbs(*args).stdout)
    p = kbs(*args, "--fact", "near(plate,fork)", "--goals", "P_", "Q_")
    assert p.returncode == 0, p.stderr
    out = json.loads(p.stdout)
    assert out["stats"]["grounding"] == "goals" and whole["stats"]["grounding"] == "whole"
    assert out["perform"] == whole["perform"] == ["increaseTilting(cup)"]
    assert "P_increaseTilting(cup)" in out["+d"]
    # near(plate,fork) reaches no goal's rule: not even read into the program
    assert all("plate" not in lit for key in ("+D", "-D", "+d", "-d") for lit in out[key])

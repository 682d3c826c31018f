"""The CLI contract: `kbs query`, `kbs theories`, `kbs swap` against a real reasoner.

Exit codes: 0 answered, 1 no reasoner answers, 2 unknown theory / bad facts / refused source.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from service_support import PLACE, REPO, Reasoner, situation

from protocol.session import free_port, loopback


def kbs(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "kbs.cli", *args],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=60,
    )


def _strip_timing(out: dict) -> dict:
    out = dict(out)
    out["stats"] = {
        k: v for k, v in out["stats"].items() if k not in ("parse_ms", "ground_ms", "infer_ms")
    }
    return out


def test_query_json_is_kbs_reason_json(shared: Reasoner, tmp_path: Path) -> None:
    facts, perform = situation(3)
    facts_file = tmp_path / "facts.json"
    facts_file.write_text(json.dumps(facts[5:]))
    fact_args = [f"--fact={f}" for f in facts[:5]]
    ask = "--ask=canPourTo(?s,?d)"
    explain = f"--explain=P_{perform[0]}"
    q = kbs(
        "query", "pour", *fact_args, "--facts", str(facts_file), ask, explain,
        "--connect", shared.endpoint, "--json",
    )  # fmt: skip
    assert q.returncode == 0, q.stderr
    all_facts = [f"--fact={f}" for f in facts]
    local = kbs("reason", str(shared.folder / "pour.dfl"), *all_facts, ask, explain, "--json")
    remote = json.loads(q.stdout)
    assert _strip_timing(remote) == _strip_timing(json.loads(local.stdout))
    assert remote["perform"] == perform and "answers" in remote and remote["explanation"]
    text = kbs("query", "pour", *[f"--fact={f}" for f in facts], "--connect", shared.endpoint)
    assert text.returncode == 0 and perform[0] in text.stdout


def test_query_exit_codes(shared: Reasoner) -> None:
    nobody = kbs("query", "pour", "--connect", loopback(free_port()), "--timeout", "1")
    assert nobody.returncode == 1 and "no reasoner answered" in nobody.stderr
    unknown = kbs("query", "nope", "--connect", shared.endpoint)
    assert unknown.returncode == 2 and "unknown theory" in unknown.stderr
    bad = kbs("query", "pour", "--fact", "near(cup,", "--connect", shared.endpoint)
    assert bad.returncode == 2 and bad.stdout == ""
    broken = kbs("query", "broken", "--connect", shared.endpoint, "--json")
    assert broken.returncode == 2 and PLACE.search(broken.stderr.splitlines()[0])
    slash = kbs("query", "a/b", "--connect", shared.endpoint)
    assert slash.returncode == 2


def test_theories_json(shared: Reasoner) -> None:
    out = kbs("theories", "--connect", shared.endpoint, "--json")
    assert out.returncode == 0, out.stderr
    rows = {r["name"]: r for r in json.loads(out.stdout)}
    assert sorted(rows) == ["broken", "drain", "pour", "scrape"]
    for r in rows.values():
        assert {"name", "version", "status", "error", "rules"} <= set(r)
    assert rows["pour"]["status"] == "ok" and rows["pour"]["error"] is None
    assert rows["broken"]["status"] == "error" and PLACE.match(rows["broken"]["error"])
    nobody = kbs("theories", "--connect", loopback(free_port()), "--timeout", "1")
    assert nobody.returncode == 1


def test_swap(start_reasoner, tmp_path: Path) -> None:
    from service_support import copy_theories

    r = start_reasoner(copy_theories(tmp_path / "th", ("pour",)))
    good = tmp_path / "good.dfl"
    good.write_text("r1: SourceRole(?s) => P_moveUp(?s)\n")
    out = kbs("swap", "pour", str(good), "--connect", r.endpoint)
    assert out.returncode == 0, out.stderr
    version = out.stdout.strip()
    assert r.infer("pour", ["SourceRole(cup)"]).version == version
    bad = tmp_path / "bad.dfl"
    bad.write_text("r1: SourceRole(?s) => P_moveUp(?s\n")
    out = kbs("swap", "pour", str(bad), "--connect", r.endpoint)
    assert out.returncode == 2 and PLACE.match(out.stderr.splitlines()[0])
    assert r.infer("pour", ["SourceRole(cup)"]).version == version
    # a file that is not UTF-8: its place, before anything is sent
    latin = tmp_path / "latin.dfl"
    latin.write_bytes(b"r1: SourceRole(?s) => P_moveUp(?s)\n# caf\xe9\n")
    out = kbs("swap", "pour", str(latin), "--connect", r.endpoint)
    assert out.returncode == 2 and PLACE.match(out.stderr), out.stderr
    assert out.stderr.startswith(f"{latin}:2:6: not UTF-8 text"), out.stderr
    assert "Traceback" not in out.stderr
    assert (
        kbs(
            "swap", "pour", str(good), "--connect", loopback(free_port()), "--timeout", "1"
        ).returncode
        == 1
    )

"""The secure bus profile with real Zenoh sessions in real processes on free loopback ports.

One ``kbs reasoner --secure`` process serves the module's tests; the test process joins it as
the identities of ``kbs certs`` (and as peers without one). Checked: a peer without a certificate
of the CA cannot join; a ``viewer`` can query but its swaps, facts, liveliness token and
queryable are refused; the ``operator`` can swap; the closed loop (`kbs up --secure`) runs with a
foreign viewer on its bus trying to break in.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import protocol as p
from kbs.cli import main as kbs_main
from kbs.commands.certs import generate, san_entries
from protocol import keys, secure
from protocol.secure import Profile, SecureError, tls_endpoint
from protocol.session import config_dict, free_port, open_session, payload_bytes, wait_alive

REPO = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.skipif(
    shutil.which("openssl") is None, reason="`kbs certs` needs the openssl command line tool"
)


def _openssl(*args: str) -> str:
    return subprocess.run(
        ["openssl", *args], capture_output=True, text=True, check=True, timeout=30
    ).stdout


@pytest.fixture(scope="module")
def certs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A cert folder with the five identities."""
    folder = tmp_path_factory.mktemp("secure") / "certs"
    generate(folder)
    return folder


# -- certificates and configs (no network) ------------------------------------------------------


def test_kbs_certs_writes_a_ca_and_private_keys_once(tmp_path: Path) -> None:
    folder = tmp_path / "c"
    argv = ["certs", str(folder), "--services", "sim,viewer", "--host", "sim.lab", "--days", "3"]
    argv += ["--host", "viewer=viewer.lab"]  # for the viewer's certificate only
    assert kbs_main(argv) == 0
    names = sorted(x.name for x in folder.iterdir())
    assert names == ["ca.crt", "ca.key", "sim.crt", "sim.key", "viewer.crt", "viewer.key"]
    assert folder.stat().st_mode & 0o777 == 0o700
    for key in folder.glob("*.key"):
        assert key.stat().st_mode & 0o777 == 0o600, key
    text = _openssl("x509", "-in", str(folder / "sim.crt"), "-noout", "-text")
    assert re.search(r"Subject: CN ?= ?sim\b", text)
    for entry in ("DNS:sim", "DNS:localhost", "IP Address:127.0.0.1", "DNS:sim.lab"):
        assert entry in text
    assert "TLS Web Server Authentication, TLS Web Client Authentication" in text
    assert "viewer.lab" not in text
    assert "DNS:viewer.lab" in _openssl("x509", "-in", str(folder / "viewer.crt"), "-text")
    _openssl("verify", "-CAfile", str(folder / "ca.crt"), str(folder / "viewer.crt"))

    before = {x.name: x.read_bytes() for x in folder.iterdir()}
    assert kbs_main(argv) == 0  # again: everything kept
    assert {x.name: x.read_bytes() for x in folder.iterdir()} == before
    assert kbs_main([*argv, "--host", "10.1.2.3"]) == 0  # a new host: certificates reissued
    assert (folder / "ca.crt").read_bytes() == before["ca.crt"]
    assert (folder / "sim.crt").read_bytes() != before["sim.crt"]
    assert "IP Address:10.1.2.3" in _openssl("x509", "-in", str(folder / "sim.crt"), "-text")
    assert kbs_main([*argv, "--force"]) == 0  # a new CA
    assert (folder / "ca.crt").read_bytes() != before["ca.crt"]
    _openssl("verify", "-CAfile", str(folder / "ca.crt"), str(folder / "sim.crt"))


def test_kbs_certs_without_openssl_says_so(tmp_path: Path, monkeypatch, capsys) -> None:
    monkeypatch.setattr("kbs.commands.certs.shutil.which", lambda name: None)
    assert kbs_main(["certs", str(tmp_path / "c")]) == 2
    assert "openssl" in capsys.readouterr().err
    assert kbs_main(["certs", str(tmp_path / "c"), "--services", "a/b"]) == 2


def test_san_entries_tell_names_from_addresses() -> None:
    assert san_entries("sim", ["10.0.0.2", "box", "::1", "sim"]) == [
        "DNS:sim",
        "DNS:localhost",
        "IP:127.0.0.1",
        "IP:10.0.0.2",
        "DNS:box",
        "IP:::1",
    ]


def test_every_identity_gets_a_config_zenoh_accepts(certs: Path, tmp_path: Path) -> None:
    import zenoh

    for ident in secure.IDENTITIES:
        cfg = config_dict(["tcp/127.0.0.1:0"], ["tls/127.0.0.1:7447"], secure=Profile(certs, ident))
        assert cfg["listen"]["endpoints"] == ["tls/127.0.0.1:0"]
        assert cfg["transport"]["link"]["tls"]["listen_certificate"].endswith(f"{ident}.crt")
        assert cfg["access_control"]["default_permission"] == "deny"
        zenoh.Config.from_json5(json.dumps(cfg))  # raises on an unknown key or a bad value
    # a config file gets the same profile on top, its own endpoints made TLS
    path = tmp_path / "z.json5"
    path.write_text('{mode: "peer", connect: {endpoints: ["tcp/127.0.0.1:7447"]}}')
    from protocol.session import make_config

    z = make_config(config_file=str(path), secure=Profile(certs, "viewer"))
    assert json.loads(z.get_json("connect/endpoints")) == ["tls/127.0.0.1:7447"]
    assert json.loads(z.get_json("transport/link/tls/enable_mtls")) is True
    assert json.loads(z.get_json("access_control/enabled")) is True
    with pytest.raises(SecureError, match="TLS links only"):
        tls_endpoint("udp/127.0.0.1:7447")
    with pytest.raises(SecureError, match="kbs certs"):
        config_dict(secure=Profile(certs, "nobody"))


def test_a_missing_identity_ends_the_command_with_a_hint(certs: Path) -> None:
    with pytest.raises(SystemExit, match=r"no nobody\.crt.*kbs certs"):
        kbs_main(["theories", "--secure", str(certs), "--identity", "nobody"])


def test_kbs_up_checks_the_folder_before_starting_anything(tmp_path: Path, capsys) -> None:
    generate(tmp_path / "c", ["reasoner", "sim"])  # no controller, no viewer
    assert kbs_main(["up", "pour", "--secure", str(tmp_path / "c")]) == 2
    err = capsys.readouterr().err
    assert "controller.crt" in err and "kbs certs" in err


def test_the_readme_shows_the_policy_that_is_enforced() -> None:
    readme = (REPO / "protocol" / "README.md").read_text()
    assert secure.policy_table() in readme


# -- one secure reasoner, and peers of every kind ------------------------------------------------


@dataclass
class Bus:
    """A secure reasoner process and sessions of the operator and the controller on its bus."""

    endpoint: str
    port: int
    certs: Path
    operator: Any
    controller: Any
    log: Path

    def version(self, theory: str = "pour") -> str | None:
        """The version the reasoner serves, read by the operator."""
        (raw,) = ok_replies(self.operator, keys.theory(theory))
        return p.decode(raw, p.TheoryInfo).version

    def decisions(self, robot: str) -> Any:
        """A subscriber (the operator's) of one robot's decisions."""
        return self.operator.declare_subscriber(keys.decision(robot))


def ok_replies(session: Any, key: str, payload: bytes | None = None, timeout: float = 5.0) -> list:
    """Payloads of every ok reply to one get (empty when nobody answers in time)."""
    kwargs: dict[str, Any] = {"timeout": timeout}
    if payload is not None:
        kwargs["payload"] = payload
    return [payload_bytes(r) for r in session.get(key, **kwargs) if r.ok is not None]


def facts(robot: str, seq: int) -> bytes:
    return p.Facts(robot=robot, seq=seq, t=0.1 * seq, theory="pour", facts={}).encode()


def received(sub: Any, within: float) -> list[Any]:
    """Samples a channel subscriber got within ``within`` seconds."""
    out: list[Any] = []
    deadline = time.monotonic() + within
    while time.monotonic() < deadline:
        sample = sub.try_recv()
        if sample is None:
            time.sleep(0.02)
        else:
            out.append(sample)
    return out


@pytest.fixture(scope="module")
def bus(certs: Path, tmp_path_factory: pytest.TempPathFactory) -> Iterator[Bus]:
    base = tmp_path_factory.mktemp("reasoner")
    theories = base / "theories"
    theories.mkdir()
    shutil.copy(REPO / "theories" / "pour.dfl", theories / "pour.dfl")
    port = free_port()
    endpoint = f"tls/127.0.0.1:{port}"
    log = base / "reasoner.log"
    cmd = [sys.executable, "-m", "kbs.cli", "reasoner", "--theories", str(theories)]
    cmd += ["--secure", str(certs), "--listen", endpoint]
    with open(log, "w") as log_file:
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=log_file, cwd=REPO)
    try:
        with (
            open_session(connect=[endpoint], secure=Profile(certs, "operator")) as op,
            open_session(connect=[endpoint], secure=Profile(certs, "controller")) as ctl,
        ):
            assert wait_alive(op, "reasoner", timeout=60), log.read_text()
            assert wait_alive(ctl, "reasoner", timeout=10)
            yield Bus(endpoint, port, certs, op, ctl, log)
    finally:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def _session(cfg: dict[str, Any]) -> Any:
    import zenoh

    return zenoh.open(zenoh.Config.from_json5(json.dumps(cfg)))


def test_a_peer_without_a_certificate_of_the_ca_cannot_join(bus: Bus, tmp_path: Path) -> None:
    plain = {
        "mode": "peer",
        "listen": {"endpoints": ["tcp/127.0.0.1:0"]},
        "connect": {"endpoints": [f"tcp/127.0.0.1:{bus.port}"]},
        "scouting": {"multicast": {"enabled": False}},
    }
    no_client_cert = json.loads(json.dumps(plain))
    no_client_cert["listen"]["endpoints"] = ["tcp/127.0.0.1:0"]  # it has no pair to serve TLS
    no_client_cert["connect"]["endpoints"] = [bus.endpoint]
    no_client_cert["transport"] = {
        "link": {"tls": {"root_ca_certificate": str(bus.certs / "ca.crt")}}
    }
    rogue = tmp_path / "rogue"  # a certificate named "controller", from another CA
    generate(rogue, ["controller"])
    peers = {
        "plain tcp": plain,
        "tls without a client certificate": no_client_cert,
        "a 'controller' certificate of another CA": config_dict(
            connect=[bus.endpoint], secure=Profile(rogue, "controller")
        ),
    }
    decisions = bus.decisions("outsider")
    for seq, (what, cfg) in enumerate(peers.items(), start=1):
        s = _session(cfg)
        try:
            time.sleep(1.0)  # time enough to link, had the reasoner let it
            assert list(s.info.peers_zid()) == [], what
            req = p.InferRequest(facts=["SourceRole(cup)"]).encode()
            assert ok_replies(s, keys.infer("pour"), req, timeout=1.5) == [], what
            s.put(keys.facts("outsider"), facts("outsider", seq))
            assert received(decisions, 1.0) == [], what
        finally:
            s.close()
    # the same facts from the controller are answered: the refusals above were the identity's
    bus.controller.put(keys.facts("outsider"), facts("outsider", 10))
    assert received(decisions, 3.0), "the controller's facts got no decision"
    decisions.undeclare()


def test_a_viewer_can_query_but_not_swap_publish_facts_or_pose_as_the_reasoner(bus: Bus) -> None:
    v0 = bus.version()
    source = "r1: SourceRole(?s) => P_moveUp(?s)\n"
    with open_session(connect=[bus.endpoint], secure=Profile(bus.certs, "viewer")) as viewer:
        assert wait_alive(viewer, "reasoner", timeout=10)
        req = p.InferRequest(facts=["SourceRole(cup)"]).encode()
        (raw,) = ok_replies(viewer, keys.infer("pour"), req)
        assert p.decode(raw, p.InferReply).version == v0
        (raw,) = ok_replies(viewer, keys.THEORIES)
        assert [t["name"] for t in p.decode(raw, p.TheoryList).theories] == ["pour"]
        (raw,) = ok_replies(viewer, keys.theory("pour"))
        assert p.decode(raw, p.TheoryInfo).source  # the source may be read

        # swap by query and by put: refused, the theory unchanged
        swap = p.SwapRequest(source=source).encode()
        assert ok_replies(viewer, keys.swap("pour"), swap, timeout=2) == []
        viewer.put(keys.theory("pour"), swap)
        time.sleep(1.0)
        assert bus.version() == v0

        # facts from the viewer are dropped; the controller's, on the same key, are answered
        decisions = bus.decisions("watched")
        for seq in range(1, 4):
            viewer.put(keys.facts("watched"), facts("watched", seq))
        assert received(decisions, 1.5) == []
        bus.controller.put(keys.facts("watched"), facts("watched", 4))
        assert received(decisions, 3.0)
        decisions.undeclare()

        # a viewer may not hold the reasoner's token nor answer the reasoner's queries
        deadline = time.monotonic() + 5
        viewer_zid = str(viewer.info.zid())
        while viewer_zid not in {str(z) for z in bus.operator.info.peers_zid()}:
            assert time.monotonic() < deadline, "the viewer was never linked to the operator"
            time.sleep(0.05)
        token = viewer.liveliness().declare_token(keys.alive("reasoner", "fake"))
        fake = viewer.declare_queryable(keys.infer("pour"), lambda q: q.reply(q.key_expr, b"x"))
        time.sleep(0.5)
        from protocol.session import alive_peers

        assert alive_peers(bus.operator, "reasoner") == [keys.alive("reasoner", "0")]
        replies = ok_replies(bus.operator, keys.infer("pour"), req)
        assert [p.decode(r, p.InferReply).version for r in replies] == [v0]
        fake.undeclare()
        token.undeclare()


def test_the_operator_can_swap(bus: Bus) -> None:
    v0 = bus.version()
    (raw,) = ok_replies(bus.operator, keys.theory("pour"))
    original = p.decode(raw, p.TheoryInfo).source
    assert original
    new = original + "\nsecureTestRule: SourceRole(?s) => P_moveUp(?s)\n"
    (raw,) = ok_replies(bus.operator, keys.swap("pour"), p.SwapRequest(source=new).encode())
    reply = p.decode(raw, p.SwapReply)
    assert reply.ok, reply.diagnostics
    assert reply.version != v0 and bus.version() == reply.version
    # and back, by a put on the theory key (the other way to swap)
    bus.operator.put(keys.theory("pour"), p.SwapRequest(source=original).encode())
    deadline = time.monotonic() + 10
    while bus.version() != v0:
        assert time.monotonic() < deadline, "the operator's put did not swap the theory back"
        time.sleep(0.1)


def test_the_cli_clients_use_their_identities(bus: Bus, tmp_path: Path) -> None:
    (raw,) = ok_replies(bus.operator, keys.theory("pour"))
    source = tmp_path / "pour.dfl"
    source.write_text(p.decode(raw, p.TheoryInfo).source or "")
    env = {**os.environ, secure.ENV_SECURE: str(bus.certs)}  # as a container would set it

    def kbs(*args: str) -> subprocess.CompletedProcess[str]:
        cmd = [sys.executable, "-m", "kbs.cli", *args, "--connect", bus.endpoint]
        return subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=60, cwd=REPO)

    out = kbs("theories", "--json")  # viewer by default
    assert out.returncode == 0, out.stderr
    assert [t["name"] for t in json.loads(out.stdout)] == ["pour"]
    out = kbs("swap", "pour", str(source), "--identity", "viewer", "--timeout", "2")
    assert out.returncode == 1 and "no reasoner answered" in out.stderr
    out = kbs("swap", "pour", str(source))  # operator by default; the same text, same version
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == bus.version()


# -- the closed loop on the secure profile, with a foreign viewer trying to break in -------------


@pytest.mark.timeout(300)
def test_the_closed_loop_runs_on_the_secure_profile_despite_a_hostile_viewer(
    certs: Path, tmp_path: Path
) -> None:
    theories = tmp_path / "theories"
    theories.mkdir()
    shutil.copy(REPO / "theories" / "pour.dfl", theories / "pour.dfl")
    out_json = tmp_path / "run.json"
    cmd = [sys.executable, "-m", "kbs.cli", "up", "pour", "--secure", str(certs), "--lockstep"]
    cmd += ["--max-sim-s", "5", "--theories", str(theories), "--json", str(out_json)]
    env = {**os.environ, "TMPDIR": str(tmp_path)}  # the children's logs land in tmp_path
    proc = subprocess.Popen(
        cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env, cwd=REPO
    )
    lines: list[str] = []
    states = decisions = 0
    try:
        assert proc.stdout is not None
        endpoint = None
        for line in proc.stdout:
            lines.append(line)
            if m := re.search(r"bus\s+(tls/\S+)", line):
                endpoint = m.group(1)
                break
        assert endpoint, "".join(lines)
        with open_session(connect=[endpoint], secure=Profile(certs, "viewer")) as viewer:
            state_sub = viewer.declare_subscriber(keys.state("pr2"))
            decision_sub = viewer.declare_subscriber(keys.decision("pr2"))
            swap = p.SwapRequest(source="r1: SourceRole(?s) => P_moveUp(?s)\n").encode()
            while proc.poll() is None:
                # everything a saboteur could send: commands that end the run, junk states,
                # facts and a new theory; the services must drop all of it
                while (sample := state_sub.try_recv()) is not None:
                    st = p.try_decode(payload_bytes(sample), p.State)
                    if isinstance(st, p.ProtocolError):
                        continue  # its own junk, delivered locally
                    states += 1
                    seq = st.seq
                    stop = p.Command(
                        robot="pr2", seq=seq, t=0.0, state_seq=seq, joint_names=["base_x"],
                        qd=np.zeros(1), stop=True, done=True, reason="sabotage",
                    )  # fmt: skip
                    viewer.put(keys.command("pr2"), stop.encode())
                viewer.put(keys.command("pr2"), b"junk")
                viewer.put(keys.state("pr2"), b"junk")
                viewer.put(keys.facts("pr2"), b"junk")
                viewer.put(keys.theory("pour"), swap)
                while (sample := decision_sub.try_recv()) is not None:
                    decisions += isinstance(
                        p.try_decode(payload_bytes(sample), p.Decision), p.Decision
                    )
                time.sleep(0.02)
        rest, _ = proc.communicate(timeout=120)
        lines.append(rest)
    finally:
        if proc.poll() is None:
            proc.terminate()
            proc.wait(timeout=30)
    text = "".join(lines)
    result = json.loads(out_json.read_text())
    assert result["ended"] == "timeout" and result["duration_s"] >= 5.0, text
    assert states > 50 and decisions > 0  # the viewer saw the run
    versions = {d["version"] for d in result["decisions"]}
    assert len(versions) == 1, versions  # never swapped
    logs = "".join(x.read_text() for x in (tmp_path / "kbs-runs").glob("*/*.log"))
    assert "command refused" not in logs and "sabotage" not in logs
    assert "undecodable" not in logs and "not_msgpack" not in logs

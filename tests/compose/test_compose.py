"""docker-compose.yml: a valid compose file whose services run real `kbs` subcommands.

No Docker engine runs here, so the file is checked with `docker-compose config` (Debian's
docker-compose) and each service's command is parsed by the real `kbs` argument parser.
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest
import yaml

from kbs.cli import build_parser

REPO = Path(__file__).resolve().parents[2]


def _config() -> dict:
    exe = shutil.which("docker-compose")
    if exe is None:
        pytest.skip("docker-compose (Debian package) is not installed")
    out = subprocess.run(
        [exe, "-f", str(REPO / "docker-compose.yml"), "config"],
        capture_output=True,
        text=True,
        check=True,
        timeout=60,
    )
    return yaml.safe_load(out.stdout)


def test_compose_file_is_valid_and_has_the_three_services() -> None:
    services = _config()["services"]
    assert {"reasoner", "sim", "controller"} <= set(services)
    assert services["reasoner"]["volumes"], "theories must be mounted for hot swap"


def test_every_service_command_is_a_real_kbs_subcommand() -> None:
    services = _config()["services"]
    parser = build_parser()
    for name in ("reasoner", "sim", "controller"):
        cmd = services[name]["command"]
        args = parser.parse_args(cmd)  # raises SystemExit on an unknown command or option
        assert args.command == cmd[0], name


def test_dockerfile_installs_the_locked_environment() -> None:
    text = (REPO / "Dockerfile").read_text()
    assert "uv sync --frozen" in text and 'ENTRYPOINT ["kbs"]' in text


SECURE = ("reasoner-secure", "sim-secure", "controller-secure")


def test_the_secure_profile_runs_every_service_with_its_own_certificate() -> None:
    """`--profile secure`: a one-shot `kbs certs`, then the three services with `--secure`, each
    listening on a host name that its own certificate names (gossip hands it to the others, and
    TLS checks it), and never an open `tcp/` endpoint."""
    from kbs.commands.certs import hosts_of, san_entries
    from protocol.secure import identity_for, tls_endpoint

    services = _config()["services"]
    parser = build_parser()
    certs = services["certs"]
    assert certs["profiles"] == ["secure"]
    certs_args = parser.parse_args(certs["command"])
    assert certs_args.command == "certs"
    certs_mount = next(v for v in certs["volumes"] if v.endswith(":/certs:rw"))
    for name in SECURE:
        svc = services[name]
        assert svc["profiles"] == ["secure"], name
        assert "certs" in svc["depends_on"], name
        assert f"{certs_mount.rsplit(':', 2)[0]}:/certs:ro" in svc["volumes"], name
        args = parser.parse_args(svc["command"])
        assert str(args.secure) == "/certs", name
        ident = args.identity or identity_for(args.command)
        assert ident == name.removesuffix("-secure")
        for ep in (args.listen or []) + (args.connect or []):
            assert ep.startswith("tls/"), (name, ep)
        sans = san_entries(ident, hosts_of(ident, certs_args.host))
        for ep in args.listen or []:
            host = tls_endpoint(ep).split("/", 1)[1].rsplit(":", 1)[0]
            assert host == "0.0.0.0" or f"DNS:{host}" in sans, (name, host, sans)
        for ep in args.connect or []:  # the peer connected to names that host in its certificate
            host = ep.split("/", 1)[1].rsplit(":", 1)[0]
            peer = host.removesuffix("-secure")
            assert f"DNS:{host}" in san_entries(peer, hosts_of(peer, certs_args.host)), ep
    # the open services stay as they were: no certificates needed
    for name in ("reasoner", "sim", "controller"):
        assert "profiles" not in services[name] and "--secure" not in services[name]["command"]


def test_certificates_stay_out_of_git_and_the_image() -> None:
    assert "/certs/" in (REPO / ".gitignore").read_text().splitlines()
    assert "certs" in (REPO / ".dockerignore").read_text().splitlines()
    assert "openssl" in (REPO / "Dockerfile").read_text()  # the certs service runs kbs certs

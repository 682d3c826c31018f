"""Generate a local CA and one key + certificate per identity for the secure bus profile.

Writes into DIR (created with mode 0700):

  ca.crt, ca.key               the local certificate authority (ca.key: keep it on this machine)
  <identity>.crt, .key         one per identity, signed by the CA, CN = the identity

The identities are the three services (reasoner, sim, controller) and the two client roles
(operator: may hot-swap theories; viewer: read only); see protocol/README.md for who may do
what. Each certificate is for both sides of a TLS link (serverAuth and clientAuth) and names
DNS:<identity>, DNS:localhost and IP:127.0.0.1, plus every --host (a DNS name or an IP address;
IDENTITY=NAME for one identity's certificate only) so peers that connect to it by that name can
verify it. Keys are EC P-256, mode 0600.

Run it again and it reuses the CA and every certificate that still verifies against it and
already names the requested hosts; --force makes a new CA and reissues everything. Needs the
`openssl` command line tool.

  kbs certs certs/
  kbs certs certs/ --host 10.0.0.2 --host sim=sim.lab --host controller=robot1.lab
  kbs reasoner --theories theories --secure certs/ --listen tls/127.0.0.1:7447
"""

from __future__ import annotations

import argparse
import ipaddress
import os
import secrets
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path

#: Identities issued when --services is not given (protocol.secure.IDENTITIES).
DEFAULT_IDENTITIES = ("reasoner", "sim", "controller", "operator", "viewer")
CA_NAME = "kbs-local-ca"


class CertError(RuntimeError):
    """Certificates could not be made (no openssl, an openssl failure, a bad name)."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``kbs certs``."""
    parser.add_argument("dir", metavar="DIR", type=Path, help="folder for the CA, keys and certs")
    parser.add_argument(
        "--services",
        default=",".join(DEFAULT_IDENTITIES),
        metavar="A,B,...",
        help=f"identities to issue, comma separated (default: {','.join(DEFAULT_IDENTITIES)})",
    )
    parser.add_argument(
        "--host",
        action="append",
        default=[],
        metavar="[IDENTITY=]NAME",
        help="another DNS name or IP address the certificates are valid for; with IDENTITY=, "
        "only that identity's (repeatable)",
    )
    parser.add_argument(
        "--days", type=int, default=825, help="validity of new certificates (default 825)"
    )
    parser.add_argument(
        "--force", action="store_true", help="make a new CA and reissue every certificate"
    )


def _openssl() -> str:
    exe = shutil.which("openssl")
    if exe is None:
        raise CertError(
            "the `openssl` command line tool is not installed (Debian: apt-get install openssl)"
        )
    return exe


def _run(*args: str) -> str:
    """Run openssl with ``args``; its stdout, or :class:`CertError` with its stderr."""
    proc = subprocess.run(
        [_openssl(), *args], capture_output=True, text=True, stdin=subprocess.DEVNULL, check=False
    )
    if proc.returncode != 0:
        raise CertError(f"openssl {args[0]} failed: {proc.stderr.strip()}")
    return proc.stdout


def _new_key(path: Path) -> None:
    """An EC P-256 private key (PKCS#8 PEM) at ``path``, readable by its owner only."""
    tmp = path.with_suffix(".key.tmp")
    tmp.unlink(missing_ok=True)
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    os.close(fd)
    _run("genpkey", "-algorithm", "EC", "-pkeyopt", "ec_paramgen_curve:P-256", "-out", str(tmp))
    os.chmod(tmp, 0o600)
    os.replace(tmp, path)


def _serial() -> str:
    return "0x" + secrets.token_hex(16)


def san_entries(identity: str, hosts: Sequence[str]) -> list[str]:
    """The subjectAltName entries of an identity's certificate, e.g. ``DNS:sim``, ``IP:...``."""
    out: list[str] = []
    for name in (identity, "localhost", "127.0.0.1", *hosts):
        try:
            entry = f"IP:{ipaddress.ip_address(name)}"
        except ValueError:
            entry = f"DNS:{name}"
        if entry not in out:
            out.append(entry)
    return out


def _make_ca(folder: Path, days: int) -> None:
    _new_key(folder / "ca.key")
    _run(
        "req", "-x509", "-new", "-key", str(folder / "ca.key"), "-sha256",
        "-days", str(days), "-subj", f"/CN={CA_NAME}", "-set_serial", _serial(),
        "-addext", "basicConstraints=critical,CA:TRUE,pathlen:0",
        "-addext", "keyUsage=critical,keyCertSign,cRLSign",
        "-addext", "subjectKeyIdentifier=hash",
        "-out", str(folder / "ca.crt"),
    )  # fmt: skip


def _issue(folder: Path, identity: str, hosts: Sequence[str], days: int) -> None:
    key, crt = folder / f"{identity}.key", folder / f"{identity}.crt"
    _new_key(key)
    with tempfile.TemporaryDirectory(prefix="kbs-certs-") as tmp:
        csr, ext = Path(tmp) / "req.csr", Path(tmp) / "ext.cnf"
        _run("req", "-new", "-key", str(key), "-subj", f"/CN={identity}", "-out", str(csr))
        ext.write_text(
            "basicConstraints=critical,CA:FALSE\n"
            "keyUsage=critical,digitalSignature\n"
            "extendedKeyUsage=serverAuth,clientAuth\n"
            f"subjectAltName={','.join(san_entries(identity, hosts))}\n"
            "subjectKeyIdentifier=hash\n"
            "authorityKeyIdentifier=keyid\n"
        )
        _run(
            "x509", "-req", "-in", str(csr), "-CA", str(folder / "ca.crt"),
            "-CAkey", str(folder / "ca.key"), "-set_serial", _serial(), "-sha256",
            "-days", str(days), "-extfile", str(ext), "-out", str(crt),
        )  # fmt: skip


def _san(printed: str) -> str:
    """An entry as ``openssl x509 -ext`` prints it, in :func:`san_entries`' spelling."""
    kind, _, value = printed.strip().partition(":")
    if kind == "IP Address":
        try:
            return f"IP:{ipaddress.ip_address(value.strip())}"
        except ValueError:
            return printed.strip()
    return printed.strip()


def _still_good(folder: Path, identity: str, hosts: Sequence[str]) -> bool:
    """The identity's key and certificate exist, verify against the CA and name every host."""
    key, crt = folder / f"{identity}.key", folder / f"{identity}.crt"
    if not (key.is_file() and crt.is_file()):
        return False
    try:
        _run("verify", "-CAfile", str(folder / "ca.crt"), str(crt))
        text = _run("x509", "-in", str(crt), "-noout", "-subject", "-ext", "subjectAltName")
        cert_pub = _run("x509", "-in", str(crt), "-noout", "-pubkey")
        key_pub = _run("pkey", "-in", str(key), "-pubout")
    except CertError:
        return False
    names = {_san(s) for s in text.replace("\n", ",").split(",")}
    wanted = set(san_entries(identity, hosts))
    return f"CN={identity}" in text.replace(" ", "") and wanted <= names and cert_pub == key_pub


def hosts_of(identity: str, hosts: Sequence[str]) -> list[str]:
    """The ``--host`` values that apply to ``identity``: plain ones and ``identity=NAME`` ones."""
    out = []
    for h in hosts:
        who, sep, name = h.partition("=")
        if not sep:
            out.append(h)
        elif who == identity:
            out.append(name)
    return out


def generate(
    folder: Path,
    identities: Sequence[str] = DEFAULT_IDENTITIES,
    hosts: Sequence[str] = (),
    days: int = 825,
    force: bool = False,
) -> dict[str, str]:
    """Make (or complete) the cert folder; returns what was done per file stem (for the log).

    ``hosts`` are extra names for every certificate, or ``identity=name`` for one. Existing CA
    kept unless ``force``; an identity's pair is kept when :func:`_still_good`.
    """
    from protocol.keys import check_name

    for ident in identities:
        check_name(ident, "identity")
    for h in hosts:
        name = h.partition("=")[2] if "=" in h else h
        if not name.strip() or any(c in h for c in ", /"):
            raise CertError(f"--host {h!r}: expected NAME, an IP address or IDENTITY=NAME")
    if days < 1:
        raise CertError("--days must be at least 1")
    _openssl()
    folder.mkdir(parents=True, exist_ok=True)
    os.chmod(folder, 0o700)
    done: dict[str, str] = {}
    if force or not ((folder / "ca.key").is_file() and (folder / "ca.crt").is_file()):
        _make_ca(folder, days)
        done["ca"] = "new"
        force = True  # certificates of an older CA no longer verify
    else:
        done["ca"] = "kept"
    for ident in identities:
        mine = hosts_of(ident, hosts)
        if not force and _still_good(folder, ident, mine):
            done[ident] = "kept"
        else:
            _issue(folder, ident, mine, days)
            done[ident] = "new"
    return done


def run(args: argparse.Namespace) -> int:
    """Write the folder; 0 when done, 2 for a bad argument or when openssl is missing/fails."""
    from protocol.keys import BadName

    identities = [s.strip() for s in args.services.split(",") if s.strip()]
    if not identities:
        print("kbs certs: --services names no identity", file=sys.stderr)
        return 2
    try:
        done = generate(args.dir, identities, args.host, args.days, args.force)
    except (CertError, BadName, OSError) as exc:
        print(f"kbs certs: {exc}", file=sys.stderr)
        return 2
    for stem, what in done.items():
        print(f"{what:<4}  {args.dir / (stem + '.crt')}")
    print(f"kbs certs: {args.dir} ready; use it with --secure {args.dir}")
    return 0

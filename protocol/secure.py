"""The secure bus profile: Zenoh TLS with mutual authentication plus access control by identity.

The embedded default (``protocol.session``) is an open bus on loopback. For a bus that leaves one
machine, every process gets, from one folder of certificates made by ``kbs certs DIR``:

- TLS on every link, both sides presenting a certificate of the folder's CA (``enable_mtls``):
  a peer without such a certificate cannot open a link at all. ``tcp/`` endpoints are taken as
  ``tls/`` at the same address, so the loopback defaults keep working.
- The same access-control policy (:data:`GRANTS`), enforced by each process on what it receives
  from every link (Zenoh ``ingress``): a peer is the identity of its certificate's common name,
  and may only publish, serve, query and announce what its identity is granted. Everything else
  is dropped by the receiver (``default_permission: deny``), so the reasoner refuses facts from
  anyone but the controller and theory sources from anyone but the operator, the sim refuses
  commands from anyone but the controller, and the controller refuses states from anyone but
  the sim. A certificate of the CA with another common name is connected but may do nothing.

A Zenoh 1.x peer never forwards another peer's messages (peers link to each other directly by
gossip), so the identity a receiver checks is always the sender's own: every process carries the
whole table and the receiver's copy decides. A router in the middle would forward with its own
identity, so the profile is peer to peer; a router would have to carry the policy itself. What a
process sends is not filtered (egress allowed to the five identities): whom it sends to has
already proved who it is.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

ENV_SECURE = "KBS_SECURE_DIR"
ENV_IDENTITY = "KBS_IDENTITY"
SERVICES = ("reasoner", "sim", "controller")
CLIENTS = ("operator", "viewer")
IDENTITIES = SERVICES + CLIENTS
#: The identity a command uses when neither ``--identity`` nor ``KBS_IDENTITY`` says: each
#: service its own, ``kbs swap`` the operator, everything else (query, theories, up's own
#: observer session) the read-only viewer.
COMMAND_IDENTITY = {
    "reasoner": "reasoner",
    "sim": "sim",
    "controller": "controller",
    "swap": "operator",
}
DEFAULT_CLIENT_IDENTITY = "viewer"

#: Zenoh ACL message kinds (1.x) a process may receive from a remote.
SUBSCRIBE = ("declare_subscriber", "declare_liveliness_subscriber", "liveliness_query")
ALL_MESSAGES = (
    "put",
    "delete",
    "declare_subscriber",
    "query",
    "reply",
    "declare_queryable",
    "liveliness_token",
    "liveliness_query",
    "declare_liveliness_subscriber",
)
READ_KEYS = (
    "kbs/reasoner/theories",
    "kbs/reasoner/theory/**",
    "kbs/reasoner/infer/**",
    "kbs/reasoner/explain/**",
)
SERVED_KEYS = (*READ_KEYS, "kbs/reasoner/swap/**")


@dataclasses.dataclass(frozen=True)
class Grant:
    """What some identities may send: each (message kinds, key expressions) pair is one rule."""

    id: str
    what: str  # one line for the README's table
    identities: tuple[str, ...]
    allows: tuple[tuple[tuple[str, ...], tuple[str, ...]], ...]


#: Who may do what on the secure bus; the README's table is :func:`policy_table` of this.
GRANTS: tuple[Grant, ...] = (
    Grant(
        "observe",
        "subscribe to anything under `kbs/`; watch and query liveliness",
        IDENTITIES,
        ((SUBSCRIBE, ("kbs/**",)),),
    ),
    Grant(
        "read",
        "query `kbs/reasoner/theories`, `theory/<name>` (source), `infer/<name>`, `explain/<name>`",
        IDENTITIES,
        ((("query",), READ_KEYS),),
    ),
    Grant(
        "controller",
        "publish `kbs/<robot>/facts`, `kbs/<robot>/sim/command`, `kbs/<robot>/controller/status`; "
        "hold `kbs/alive/controller/*`",
        ("controller",),
        (
            (("put",), ("kbs/*/facts", "kbs/*/sim/command", "kbs/*/controller/status")),
            (("liveliness_token",), ("kbs/alive/controller/**",)),
        ),
    ),
    Grant(
        "sim",
        "publish `kbs/<robot>/sim/state`, `kbs/<robot>/sim/status`; hold `kbs/alive/sim/*`",
        ("sim",),
        (
            (("put",), ("kbs/*/sim/state", "kbs/*/sim/status")),
            (("liveliness_token",), ("kbs/alive/sim/**",)),
        ),
    ),
    Grant(
        "reasoner",
        "publish `kbs/<robot>/decision`, `kbs/reasoner/events`; serve and answer every "
        "`kbs/reasoner/...` query; hold `kbs/alive/reasoner/*`",
        ("reasoner",),
        (
            (("put",), ("kbs/*/decision", "kbs/reasoner/events")),
            (("declare_queryable", "reply"), SERVED_KEYS),
            (("liveliness_token",), ("kbs/alive/reasoner/**",)),
        ),
    ),
    Grant(
        "swap",
        "hot swap: put on `kbs/reasoner/theory/<name>`, query `kbs/reasoner/swap/<name>`",
        ("operator",),
        (
            (("put",), ("kbs/reasoner/theory/**",)),
            (("query",), ("kbs/reasoner/swap/**",)),
        ),
    ),
)


class SecureError(ValueError):
    """The cert folder cannot serve this identity, or an endpoint cannot be made TLS."""


@dataclasses.dataclass(frozen=True)
class Profile:
    """One process's place in the secure profile: the cert folder and the identity it uses."""

    folder: Path
    identity: str

    @property
    def ca(self) -> Path:
        """The CA certificate every peer's certificate must chain to."""
        return self.folder / "ca.crt"

    @property
    def certificate(self) -> Path:
        """This identity's certificate (CN = identity)."""
        return self.folder / f"{self.identity}.crt"

    @property
    def key(self) -> Path:
        """This identity's private key."""
        return self.folder / f"{self.identity}.key"

    def check(self) -> Profile:
        """Raise :class:`SecureError` unless the CA, certificate and key files are there."""
        from protocol.keys import BadName, check_name

        try:
            check_name(self.identity, "identity")
        except BadName as exc:
            raise SecureError(str(exc)) from None
        missing = [p.name for p in (self.ca, self.certificate, self.key) if not p.is_file()]
        if missing:
            raise SecureError(
                f"{self.folder} has no {', '.join(missing)} for identity {self.identity!r} "
                f"(make them with: kbs certs {self.folder} --services {self.identity})"
            )
        return self


def tls_endpoint(endpoint: str) -> str:
    """``endpoint`` as a TLS endpoint: ``tcp/A`` becomes ``tls/A``, ``tls/A`` stays."""
    proto, sep, rest = endpoint.partition("/")
    if sep and proto in ("tcp", "tls"):
        return f"tls/{rest}"
    raise SecureError(f"the secure profile uses TLS links only; cannot use {endpoint!r}")


def tls_section(profile: Profile) -> dict[str, Any]:
    """``transport/link/tls``: this identity's pair on both sides, the CA, mTLS on."""
    key, crt = str(profile.key.resolve()), str(profile.certificate.resolve())
    return {
        "root_ca_certificate": str(profile.ca.resolve()),
        "listen_private_key": key,
        "listen_certificate": crt,
        "connect_private_key": key,
        "connect_certificate": crt,
        "enable_mtls": True,
        "verify_name_on_connect": True,
        "close_link_on_expiration": True,
    }


def access_control() -> dict[str, Any]:
    """The ``access_control`` section every process of the secure profile carries."""
    rules: list[dict[str, Any]] = [
        {
            "id": f"{g.id}-{i}",
            "messages": list(messages),
            "flows": ["ingress"],
            "permission": "allow",
            "key_exprs": list(key_exprs),
        }
        for g in GRANTS
        for i, (messages, key_exprs) in enumerate(g.allows)
    ]
    rules.append(
        {
            "id": "send",
            "messages": list(ALL_MESSAGES),
            "flows": ["egress"],
            "permission": "allow",
            "key_exprs": ["**"],
        }
    )
    subjects = [{"id": ident, "cert_common_names": [ident]} for ident in IDENTITIES]
    policies = [
        {
            "id": g.id,
            "rules": [f"{g.id}-{i}" for i in range(len(g.allows))],
            "subjects": list(g.identities),
        }
        for g in GRANTS
    ]
    policies.append({"id": "send", "rules": ["send"], "subjects": list(IDENTITIES)})
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": rules,
        "subjects": subjects,
        "policies": policies,
    }


def apply(cfg: dict[str, Any], profile: Profile) -> dict[str, Any]:
    """A copy of a kbs config dict (``session.config_dict``) on the secure profile."""
    profile.check()
    out = json.loads(json.dumps(cfg))
    for section in ("listen", "connect"):
        eps = out.get(section, {}).get("endpoints", [])
        out.setdefault(section, {})["endpoints"] = [tls_endpoint(e) for e in eps]
    link = out.setdefault("transport", {}).setdefault("link", {})
    link["tls"] = tls_section(profile)
    link["protocols"] = ["tls"]  # no other kind of link is opened or accepted
    out["access_control"] = access_control()
    return out


def apply_to_config(cfg: Any, profile: Profile) -> Any:
    """Put a ``zenoh.Config`` (from a file) on the secure profile, endpoints made TLS."""
    profile.check()
    for section in ("listen", "connect"):
        eps = json.loads(cfg.get_json(f"{section}/endpoints"))
        if isinstance(eps, dict):  # per-mode endpoints: {"peer": [...], "router": [...]}
            eps = {mode: [tls_endpoint(e) for e in v] for mode, v in eps.items()}
        else:
            eps = [tls_endpoint(e) for e in eps]
        cfg.insert_json5(f"{section}/endpoints", json.dumps(eps))
    for name, value in tls_section(profile).items():
        cfg.insert_json5(f"transport/link/tls/{name}", json.dumps(value))
    cfg.insert_json5("transport/link/protocols", json.dumps(["tls"]))
    cfg.insert_json5("access_control", json.dumps(access_control()))
    return cfg


def check_folder(folder: Path, identities: Sequence[str] = IDENTITIES) -> None:
    """Raise :class:`SecureError` unless ``folder`` serves every one of ``identities``."""
    for ident in identities:
        Profile(Path(folder), ident).check()


def add_secure_arguments(parser: argparse.ArgumentParser | Any, identity: bool = True) -> None:
    """``--secure DIR`` (or ``$KBS_SECURE_DIR``) and, unless ``identity`` is False,
    ``--identity NAME`` (or ``$KBS_IDENTITY``)."""
    parser.add_argument(
        "--secure",
        metavar="DIR",
        type=Path,
        default=os.environ.get(ENV_SECURE) or None,
        help=f"secure profile: TLS with the certificates in DIR (kbs certs) and access control "
        f"(default: ${ENV_SECURE})",
    )
    if not identity:
        return
    parser.add_argument(
        "--identity",
        metavar="NAME",
        default=os.environ.get(ENV_IDENTITY) or None,
        help=f"identity (certificate) to use with --secure: {', '.join(IDENTITIES)} (default: "
        f"the service's own; operator for swap, viewer for other clients; ${ENV_IDENTITY})",
    )


def identity_for(command: str | None) -> str:
    """The default identity of a ``kbs`` subcommand (:data:`COMMAND_IDENTITY`)."""
    return COMMAND_IDENTITY.get(command or "", DEFAULT_CLIENT_IDENTITY)


def profile_from_args(args: argparse.Namespace) -> Profile | None:
    """The profile asked for by ``--secure``/``--identity``, or None for the open default.

    A cert folder that cannot serve the identity ends the command with a one-line message
    (``SystemExit``), since this is only called while setting up a command's session.
    """
    folder = getattr(args, "secure", None)
    if not folder:
        return None
    command = getattr(args, "command", None)
    ident = getattr(args, "identity", None) or identity_for(command)
    try:
        return Profile(Path(folder), ident).check()
    except SecureError as exc:
        raise SystemExit(f"kbs {command or ''}: --secure: {exc}".replace("  ", " ")) from None


def policy_table(grants: Sequence[Grant] = GRANTS) -> str:
    """The markdown table of :data:`GRANTS`: what may be sent (rows) by which identity."""
    lines = [
        "| may send | " + " | ".join(f"`{i}`" for i in IDENTITIES) + " |",
        "| --- |" + " :-: |" * len(IDENTITIES),
    ]
    for g in grants:
        marks = " | ".join("yes" if i in g.identities else "-" for i in IDENTITIES)
        lines.append(f"| {g.what} | {marks} |")
    return "\n".join(lines)

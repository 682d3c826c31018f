"""The flags several commands share (kbs/commands/common.py): same spelling everywhere, the
per-command defaults as before, logging set up once in `kbs.cli.main`, endpoint defaults."""

from __future__ import annotations

import argparse
import logging

import pytest

from kbs.cli import build_parser, main
from protocol.session import DEFAULT_LISTEN, REASONER_ENDPOINT, default_endpoints

#: The arguments each command needs to parse at all.
REQUIRED = {
    "sim": [],
    "controller": ["--task", "pour"],
    "reasoner": ["--theories", "theories"],
    "query": ["pour"],
    "theories": [],
    "swap": ["pour", "new.dfl"],
    "reason": ["theories/pour.dfl"],
    "up": ["pour"],
    "demo": [],
    "eval": ["pour"],
    "view": [],
}
SERVICES = ("sim", "controller", "reasoner")
CLIENTS = ("query", "theories", "swap")


def parse(command: str, *args: str) -> argparse.Namespace:
    return build_parser().parse_args([command, *REQUIRED[command], *args])


@pytest.mark.parametrize("command", SERVICES)
def test_services_take_the_zenoh_flags(command: str) -> None:
    args = parse(command, "--listen", "tcp/127.0.0.1:1", "--connect", "a", "--connect", "b")
    assert args.listen == ["tcp/127.0.0.1:1"] and args.connect == ["a", "b"]
    assert parse(command, "--zenoh-config", "z.json5").zenoh_config == "z.json5"
    defaults = parse(command)
    assert defaults.listen is None and defaults.connect is None and defaults.zenoh_config is None


@pytest.mark.parametrize("command", CLIENTS)
def test_clients_connect_but_do_not_listen(command: str) -> None:
    args = parse(command, "--connect", "tcp/10.0.0.2:7447", "--timeout", "1.5")
    assert args.connect == ["tcp/10.0.0.2:7447"] and args.timeout == 1.5
    assert parse(command).timeout == 5.0
    with pytest.raises(SystemExit):
        parse(command, "--listen", "tcp/127.0.0.1:1")


@pytest.mark.parametrize(
    ("command", "default"),
    [("sim", True), ("controller", True), ("up", None), ("demo", None)],
)
def test_clock_flags_and_each_commands_default(command: str, default: bool | None) -> None:
    assert parse(command).lockstep is default
    assert parse(command, "--lockstep").lockstep is True
    assert parse(command, "--realtime").lockstep is False
    with pytest.raises(SystemExit):
        parse(command, "--lockstep", "--realtime")


def test_up_is_lockstep_unless_viewed() -> None:
    from kbs.commands.up import config_from_args

    assert config_from_args(parse("up"), "pour").lockstep is True
    assert config_from_args(parse("up", "--view"), "pour").lockstep is False
    assert config_from_args(parse("up", "--view", "--lockstep"), "pour").lockstep is True
    assert config_from_args(parse("up", "--realtime"), "pour").lockstep is False


@pytest.mark.parametrize("command", SERVICES)
def test_log_level_and_verbose_are_one_flag(command: str) -> None:
    assert parse(command).log_level == "INFO"
    assert parse(command, "-v").log_level == "DEBUG"
    assert parse(command, "--verbose").log_level == "DEBUG"
    assert parse(command, "--log-level", "warning").log_level == "WARNING"
    with pytest.raises(SystemExit):
        parse(command, "--log-level", "chatty")


@pytest.mark.parametrize("command", ["sim", "controller", "up", "demo", "eval"])
def test_robot(command: str) -> None:
    assert parse(command).robot == "pr2"
    assert parse(command, "--robot", "tiago").robot == "tiago"
    with pytest.raises(SystemExit):
        parse(command, "--robot", "r2d2")


@pytest.mark.parametrize("command", ["controller", "reasoner"])
def test_id(command: str) -> None:
    assert parse(command).id == "0"
    assert parse(command, "--id", "lab").id == "lab"


@pytest.mark.parametrize("command", ["up", "demo", "eval"])
def test_episode_flags(command: str) -> None:
    args = parse(command, "--theory", "pour_precise", "--max-sim-s", "5", "--max-wall-s", "60")
    assert (args.theory, args.max_sim_s, args.max_wall_s) == ("pour_precise", 5.0, 60.0)
    defaults = parse(command)
    assert defaults.theory is None and defaults.max_sim_s is None
    assert defaults.max_wall_s == 1800.0 and defaults.theories.name == "theories"


def test_switches_keep_their_spellings() -> None:
    assert parse("reasoner").watch is True and parse("reasoner", "--no-watch").watch is False
    assert parse("reasoner").remote_swap == "on"
    assert parse("reasoner", "--remote-swap", "off").remote_swap == "off"
    assert parse("demo").video is True and parse("demo", "--no-video").video is False


def test_reason_and_query_share_the_inference_flags() -> None:
    flags = ("--fact", "a", "--fact=-b", "--ask", "c(?x)", "--explain", "a", "--json")
    for command in ("reason", "query"):
        args = parse(command, *flags, "--team-defeat", "off")
        assert args.fact == ["a", "-b"] and args.ask == ["c(?x)"] and args.explain == ["a"]
        assert args.json and args.team_defeat == "off"
    local, remote = parse("reason"), parse("query")
    assert (local.ambiguity, local.team_defeat, local.well_founded) == ("propagating", "on", "on")
    # an option a client is not given is not sent: the reasoner's own default applies
    assert (remote.ambiguity, remote.team_defeat, remote.well_founded) == (None, None, None)


def test_main_sets_logging_up_only_for_commands_with_a_log_level(monkeypatch) -> None:
    calls: list[dict] = []
    monkeypatch.setattr(logging, "basicConfig", lambda **kw: calls.append(kw))
    ran: list[argparse.Namespace] = []

    def fake_build_parser() -> argparse.ArgumentParser:
        from kbs.commands.common import logging_parent

        p = argparse.ArgumentParser()
        sub = p.add_subparsers(dest="command")
        sub.add_parser("svc", parents=[logging_parent()]).set_defaults(_run=ran.append)
        sub.add_parser("tool").set_defaults(_run=ran.append)
        return p

    monkeypatch.setattr("kbs.cli.build_parser", fake_build_parser)
    assert main(["tool"]) == 0 and calls == []
    assert main(["svc", "-v"]) == 0
    assert [c["level"] for c in calls] == ["DEBUG"] and len(ran) == 2


def test_endpoint_defaults(monkeypatch) -> None:
    for var in ("ZENOH_CONFIG", "KBS_LISTEN", "KBS_CONNECT"):
        monkeypatch.delenv(var, raising=False)
    reasoner = {"default_listen": REASONER_ENDPOINT}
    client = {"default_connect": REASONER_ENDPOINT}
    assert default_endpoints(**reasoner) == ([REASONER_ENDPOINT], [])
    assert default_endpoints(listen=["x"], **reasoner) == (["x"], [])
    assert default_endpoints(connect=["r"], **reasoner) == ([], ["r"])  # joins another's bus
    assert default_endpoints(config_file="z", **reasoner) == ([], [])
    assert default_endpoints(**client) == ([], [REASONER_ENDPOINT])
    assert default_endpoints(connect=["r"], **client) == ([], ["r"])
    assert default_endpoints(config_file="z", **client) == ([], [])
    assert default_endpoints() == ([], [])  # sim, controller: config_dict adds DEFAULT_LISTEN
    monkeypatch.setenv("KBS_LISTEN", "tcp/0.0.0.0:0")
    assert default_endpoints(**reasoner) == ([], [])
    assert default_endpoints(**client) == ([], [REASONER_ENDPOINT])  # must still find it
    monkeypatch.setenv("KBS_CONNECT", "tcp/router:7447")
    assert default_endpoints(**client) == ([], [])
    assert DEFAULT_LISTEN != REASONER_ENDPOINT


def test_up_passes_the_command_timeout_to_a_realtime_sim_only() -> None:
    from kbs.commands.up import config_from_args
    from kbs.launcher import child_commands

    assert parse("sim").command_timeout == 0.1
    assert parse("sim", "--command-timeout", "0.25").command_timeout == 0.25
    realtime = config_from_args(parse("up", "--realtime", "--command-timeout", "0.2"), "pour")
    sim = child_commands(realtime, "tcp/127.0.0.1:1")["sim"]
    assert sim[sim.index("--command-timeout") + 1] == "0.2"
    lockstep = config_from_args(parse("up", "--command-timeout", "0.2"), "pour")
    assert "--command-timeout" not in child_commands(lockstep, "tcp/127.0.0.1:1")["sim"]


@pytest.mark.parametrize("command", ["up", "demo"])
def test_the_rerun_flags_make_the_recordings_sinks(command: str) -> None:
    from pathlib import Path

    from kbs.commands.up import config_from_args

    assert config_from_args(parse(command), "pour").rerun is None
    args = parse(command, "--record", "r.rrd", "--rerun-web", "--rerun-connect", "9876")
    target = config_from_args(args, "pour").rerun
    assert (target.save, target.web, target.connect, target.spawn) == (
        Path("r.rrd"),
        True,
        "9876",
        False,
    )
    assert config_from_args(parse(command, "--rerun"), "pour").rerun.spawn is True
    assert config_from_args(parse(command, "-v"), "pour") is not None


def test_eval_records_into_a_folder_and_view_takes_a_file() -> None:
    assert parse("eval", "--record", "recs").record.name == "recs"
    assert parse("view", "run.rrd").file.name == "run.rrd"
    assert parse("sim", "--record-size", "1280x720").record_size == (1280, 720)
    with pytest.raises(SystemExit):
        parse("sim", "--record-size", "big")

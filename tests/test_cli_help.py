"""The command lines explain themselves (issue 14): every option of ``gcs run``, ``gcs campaign``,
``gcs sweep``, ``gcs replay`` and ``sitl run`` shows its default and has a help text; the
epilogs give the exit statuses the code returns, the dashboard keys, where mocap comes from
and the fault kinds the parser accepts; and the commands the README and the docs show still
parse; and every help reads whole in an 80-column terminal."""
from __future__ import annotations

import argparse
import re
import shlex

import pytest

from contract.faults import ANCHORS, KINDS
from gcs.app import cli
from gcs.app.runner import EXIT_SAFE as SAFE_OUTCOMES
from gcs.mission.sequencer import Outcome
from sitl.app import main as sitl_main

from procs import ROOT

GCS_COMMANDS = ("run", "campaign", "sweep", "replay", "plot", "check", "identify")


def _sub(ap: argparse.ArgumentParser, name: str) -> argparse.ArgumentParser:
    (subs,) = [a for a in ap._actions if isinstance(a, argparse._SubParsersAction)]
    return subs.choices[name]


def _help_of(main, argv, capsys, monkeypatch) -> str:
    """What ``PROG ARGV --help`` prints, as the user sees it (a terminal 100 columns wide)."""
    monkeypatch.setenv("COLUMNS", "100")
    with pytest.raises(SystemExit) as info:
        main([*argv, "--help"])
    assert info.value.code == 0
    return capsys.readouterr().out


def _flat(text: str) -> str:
    return " ".join(text.split())


def _options(p: argparse.ArgumentParser):
    return [a for a in p._actions if a.option_strings and a.help is not argparse.SUPPRESS
            and not isinstance(a, argparse._HelpAction)]


def _check_defaults(p: argparse.ArgumentParser, shown: str) -> None:
    """Each option's help, as expanded by the parser's formatter, is in the text shown; each has
    a help; each that takes a value and is not required says its default, and a default that is
    a value (not None) appears as that value."""
    fmt = p._get_formatter()
    bare = "".join(shown.split())          # the help is wrapped at spaces and after hyphens
    for a in _options(p):
        assert a.help, f"{a.option_strings}: no help"
        text = _flat(fmt._expand_help(a))
        assert "".join(text.split()) in bare, f"{a.option_strings}: {text!r} not in the help"
        if a.nargs == 0 or a.required:                 # a flag (off unless given), a required option
            continue
        assert re.search(r"\(default[: ]|; default: ", text), f"{a.option_strings}: no default in {text!r}"
        if a.default is not None:
            as_written = {str(a.default)} | ({f"{a.default:g}"} if isinstance(a.default, float) else set())
            assert any(v in text for v in as_written), f"{a.option_strings}: default {a.default!r} not in {text!r}"
        assert "default: None" not in text


@pytest.mark.parametrize("cmd", GCS_COMMANDS)
def test_every_gcs_option_shows_its_default(cmd, capsys, monkeypatch):
    _check_defaults(_sub(cli.build_parser(), cmd), _help_of(cli.main, [cmd], capsys, monkeypatch))


@pytest.mark.parametrize("prog, argv", [("gcs", []), *[("gcs", [c]) for c in GCS_COMMANDS],
                                        ("sitl", []), ("sitl", ["run"]), ("sitl", ["ardupilot-json"])])
def test_every_help_fits_an_80_column_terminal(prog, argv, capsys, monkeypatch):
    """No line is longer than the terminal (it would fold mid-word), nothing is lost in the
    reflow, and an address such as mavlink-udp://127.0.0.1:14570 is never split at its hyphen."""
    main = cli.main if prog == "gcs" else sitl_main.main
    monkeypatch.setenv("COLUMNS", "80")
    with pytest.raises(SystemExit):
        main([*argv, "--help"])
    text = capsys.readouterr().out
    assert max(len(line) for line in text.splitlines()) <= 80
    assert not re.search(r"mavlink-$", text, re.M)
    wide = _help_of(main, argv, capsys, monkeypatch)
    assert _flat(text) == _flat(wide)           # the same words at 80 and 100 columns


def test_every_sitl_run_option_shows_its_default(capsys, monkeypatch):
    p = _sub(sitl_main.build_parser(), "run")
    _check_defaults(p, _help_of(sitl_main.main, ["run"], capsys, monkeypatch))
    verbose = next(a for a in p._actions if "-v" in a.option_strings)
    assert verbose.help and "--verbose" in verbose.option_strings


def _status_lines(text: str) -> dict[int, str]:
    """The epilog's ``exit status:`` block: status -> its text (continuation lines joined)."""
    block = text.split("exit status:\n", 1)[1].split("\n\n", 1)[0]
    out: dict[int, str] = {}
    for line in block.splitlines():
        m = re.match(r"^  (\d+)  (.*)$", line)
        if m:
            code = int(m[1])
            out[code] = m[2]
        else:
            out[code] += " " + line.strip()
    return out


def test_gcs_run_help_gives_the_exit_statuses_the_code_returns(capsys, monkeypatch):
    text = _help_of(cli.main, ["run"], capsys, monkeypatch)
    st = _status_lines(text)
    assert set(st) == {cli.EXIT_SAFE, cli.EXIT_UNSAFE, cli.EXIT_BAD_INPUT, cli.EXIT_TIMEOUT} == {0, 1, 2, 3}
    # the outcomes cmd_run maps to 0 (runner.EXIT_SAFE), and every other outcome to 1
    assert all(o in st[cli.EXIT_SAFE] for o in SAFE_OUTCOMES)
    assert all(o.value in st[cli.EXIT_UNSAFE] for o in Outcome if o.value not in SAFE_OUTCOMES)
    assert "Ctrl-C" in st[cli.EXIT_UNSAFE]                # an interrupted flight is reported failsafe
    assert "preflight" in st[cli.EXIT_BAD_INPUT] and "timeout" in st[cli.EXIT_TIMEOUT]


def test_gcs_run_help_gives_the_keys_mocap_sources_and_fault_kinds(capsys, monkeypatch):
    text = _help_of(cli.main, ["run"], capsys, monkeypatch)
    assert re.search(r"^  a  abort now", text, re.M) and re.search(r"^  q  abort.*quit once safe", text, re.M)
    flat = _flat(text)
    assert "--connect without --mocap" in flat and f"listens for ATT_POS_MOCAP at {cli.CONNECT_MOCAP}" in flat
    assert "--connect with --mocap" in flat
    assert all(k in flat for k in KINDS) and all(f"{a}+T" in flat for a in ANCHORS)


def test_the_mocap_default_with_connect_is_where_sitl_run_sends():
    """`gcs run --connect` without --mocap listens where a separate `sitl run` sends by default."""
    mocap_out = next(a for a in _sub(sitl_main.build_parser(), "run")._actions if "--mocap-out" in a.option_strings)
    assert cli.CONNECT_MOCAP == f"mavlink-udp://{mocap_out.default}"


def test_fan_out_help_defaults_are_the_campaigns_own(capsys, monkeypatch):
    from gcs.app import campaign
    for cmd in ("campaign", "sweep"):
        flat = _flat(_help_of(cli.main, [cmd], capsys, monkeypatch))
        assert f"(default: {campaign.DEFAULT_MAX_SIM_S:g} s)" in flat
        assert f"(default: {campaign.DEFAULT_RUN_WALL_S:g} s)" in flat
        assert f"(default: {campaign.DEFAULT_WORLD.relative_to(ROOT)}," in flat
        assert set(_status_lines(_help_of(cli.main, [cmd], capsys, monkeypatch))) == {0, 2}


def test_sitl_run_help_gives_exit_statuses_and_fault_kinds(capsys, monkeypatch):
    text = _help_of(sitl_main.main, ["run"], capsys, monkeypatch)
    st = _status_lines(text)
    assert set(st) == {0, 1, 2}
    assert "crash" in st[1] and f"{sitl_main.START_WAIT_S:g} s" in st[1] and "world file" in st[2]
    assert all(k in _flat(text) for k in KINDS)


def test_gcs_help_lists_every_command_and_points_to_its_help(capsys, monkeypatch):
    text = _help_of(cli.main, [], capsys, monkeypatch)
    (subs,) = [a for a in cli.build_parser()._actions if isinstance(a, argparse._SubParsersAction)]
    for choice in subs._choices_actions:
        assert re.search(rf"^\s+{choice.dest}\s+{re.escape(choice.help.split()[0])}", text, re.M), choice.dest
    assert "gcs CMD --help" in text


def _documented_commands():
    """Every command line of a code block in README.md and docs/*.md (4-space indented or fenced)."""
    out = []
    for path in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        for line in path.read_text(encoding="utf-8").splitlines():
            for part in line.split("&&"):
                m = re.match(r"^\s*(?:\S*/)?(gcs|sitl) (run|campaign|sweep|replay|plot)\b(.*)$", part)
                if m and line.startswith("    ") and "..." not in part:
                    rest = m[3].split("#")[0].replace("&", "").strip()
                    out.append(pytest.param(m[1], [m[2], *shlex.split(rest)], id=f"{path.name}: {m[1]} {m[2]} {rest}"))
    return out


@pytest.mark.parametrize("prog,argv", _documented_commands())
def test_documented_commands_parse(prog, argv):
    ap = cli.build_parser() if prog == "gcs" else sitl_main.build_parser()
    ap.parse_args(argv)          # SystemExit (exit 2) on an option that is gone or misspelled

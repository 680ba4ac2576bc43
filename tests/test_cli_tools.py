"""The tool subcommands of ``impedance-gym`` (once modules with their own ``main``): each answers ``--help``, and
bad input gives one line ``impedance-gym <command>: <message>`` on stderr and exit status 2, before any work."""

from __future__ import annotations

import pytest

from impedance_gym import cli

TOOLS = ("campaign-report", "campaign", "paired", "physics-check", "noise-probe", "curves", "gain-limits")


@pytest.mark.parametrize("command", TOOLS)
def test_each_tool_answers_help(command, capsys):
    with pytest.raises(SystemExit) as exit_info:
        cli.main([command, "--help"])
    assert exit_info.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith(f"usage: impedance-gym {command}") and "options:" in out


def test_the_command_line_defaults_match_the_modules():
    from impedance_gym.envs.gain_limits import ROBOTS
    from impedance_gym.eval.physics.noise_probe import NOISE_TARGETS

    assert (cli.GAIN_LIMIT_ROBOTS, cli.NOISE_TARGETS) == (ROBOTS, NOISE_TARGETS)


def _metrics_csv(folder):
    folder.mkdir()
    (folder / "metrics.csv").write_text("label,seed,episode,success\nref,0,0,1\nother,0,0,1\n")
    return str(folder)


BAD_INPUT = [
    (lambda tmp: ["campaign-report", "NoSuchTask", "--results", str(tmp / "results.md")],
     "impedance-gym campaign-report: unknown campaign 'NoSuchTask'; expected one of ["),
    (lambda tmp: ["campaign", "--runs", str(tmp), "--metric", "energy", "--png", str(tmp / "x.png")],
     "impedance-gym campaign: curve metric must be one of ['success', 'return'], got 'energy'"),
    (lambda tmp: ["paired", "--eval", _metrics_csv(tmp / "eval"), "--reference", "ref", "--metric", "luck"],
     "impedance-gym paired: unknown metric 'luck'"),
    (lambda tmp: ["noise-probe", "--env", "impedance_gym/UnitMass-v0", "--std", "0.1", "-1"],
     "impedance-gym noise-probe: std must be finite and >= 0, got -1.0"),
    (lambda tmp: ["noise-probe", "--env", "impedance_gym/Nope-v0"],
     "impedance-gym noise-probe: unknown env 'impedance_gym/Nope-v0'"),
    (lambda tmp: ["curves", "--env", "impedance_gym/Nope-v0", "--out", str(tmp / "curve.json")],
     "impedance-gym curves: unknown env id 'impedance_gym/Nope-v0'"),
    (lambda tmp: ["curves", "--plot", str(tmp / "a.json")], "impedance-gym curves: --plot needs --png"),
    (lambda tmp: ["gain-limits", "--env", "impedance_gym/Nope-v0"],
     "impedance-gym gain-limits: unknown env 'impedance_gym/Nope-v0'"),
]  # fmt: skip


@pytest.mark.parametrize(("argv", "message"), BAD_INPUT, ids=[message.split(":")[0][14:] for _, message in BAD_INPUT])
def test_bad_input_gives_one_line_and_exit_2(argv, message, tmp_path, capsys):
    args = argv(tmp_path)
    before = sorted(tmp_path.rglob("*"))
    assert cli.main(args) == 2
    captured = capsys.readouterr()
    assert captured.err.startswith(message) and captured.err.count("\n") == 1, captured.err
    assert captured.out == ""  # nothing printed before the check (no table header, no partial output)
    assert sorted(tmp_path.rglob("*")) == before  # and nothing written


def test_physics_check_takes_no_arguments(capsys):
    # It measures fixed cases and reads no input, so it has no typed error of its own: argparse refuses extras.
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["physics-check", "--env", "impedance_gym/Reach-v0"])
    assert exit_info.value.code == 2 and "unrecognized arguments: --env" in capsys.readouterr().err

"""eval.physics.noise_probe through gym.make: large noise breaks PegInHole-v1's part, none leaves the scripted start,
noise only where asked, and bad arguments fail before any env is built."""

import pytest

from impedance_gym.cli import main
from impedance_gym.eval.physics.noise_probe import probe

ENV_ID = "impedance_gym/PegInHole-v1"
FIXED = {"fixed_gains": {"K": [500, 500, 2500, 50, 50, 50], "damping_ratio": 1.5}}


@pytest.mark.slow  # 8 PegInHole-v1 episodes of up to 170 steps: 8-9 s on 2 shared cores
def test_large_noise_breaks_the_part_and_no_noise_mostly_does_not() -> None:
    # Measured on seeds 5000-5029: std 0.22 on every slice at residual_scale 0.2 broke the part in 30 of 30 episodes
    # (mean length 49 steps); without noise (the scripted start at these gains) in 8 of 30, 18 of 30 successes.
    noisy = probe(ENV_ID, gains="variable_kd", residual_scale=0.2, std=0.22, episodes=4, env_kwargs=FIXED)
    quiet = probe(ENV_ID, gains="variable_kd", residual_scale=0.2, std=0.0, episodes=4, env_kwargs=FIXED)
    assert noisy.broken == 4 and noisy.success == 0 and noisy.mean_length < 100
    assert quiet.broken <= 2 and quiet.success >= 1 and quiet.mean_length > 140


@pytest.mark.slow  # 4 PegInHole-v1 episodes of 170 steps: 6-7 s on 2 shared cores
def test_noise_on_the_gains_of_a_fixed_gain_env_is_no_noise() -> None:
    # gains="fixed" has no gain slices: noise "on gains" must then change nothing (the same episodes as std 0).
    on_gains = probe(ENV_ID, gains="fixed", residual_scale=0.2, std=0.5, on="gains", episodes=2, env_kwargs=FIXED)
    quiet = probe(ENV_ID, gains="fixed", residual_scale=0.2, std=0.0, episodes=2, env_kwargs=FIXED)
    assert (on_gains.broken, on_gains.success, on_gains.mean_length) == (quiet.broken, quiet.success, quiet.mean_length)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"std": -0.1}, "std"),
        ({"std": float("nan")}, "std"),
        ({"on": "mass"}, "on must"),
        ({"episodes": 0}, "episodes"),
    ],
)
def test_bad_arguments_raise_before_an_env_is_built(kwargs: dict, match: str) -> None:
    # An unregistered id shows that no env was built: gym.make would raise NameNotFound, not ValueError.
    args = {"gains": "variable_kd", "residual_scale": 0.2, "std": 0.1, **kwargs}
    with pytest.raises(ValueError, match=match):
        probe("impedance_gym/NoSuchTask-v0", **args)


@pytest.mark.slow  # over a second of CPU: the slow tier (make test-all)
def test_command_line_prints_one_row_per_cell(capsys: pytest.CaptureFixture) -> None:
    argv = ["--env", ENV_ID, "--gains", "fixed", "--std", "0", "0.3", "--on", "trajectory", "--episodes", "1"]
    assert main(["noise-probe", *argv]) == 0
    rows = [line for line in capsys.readouterr().out.splitlines() if line.startswith("| 0.2 |")]
    assert [row.split(" | ")[1] for row in rows] == ["0", "0.3"]

"""Paired differences against a reference configuration (``impedance_gym.eval.stats.paired``)."""

import numpy as np
import pandas as pd
import pytest

from impedance_gym.cli import main
from impedance_gym.eval.oracle import OracleError
from impedance_gym.eval.stats.paired import PairingError, markdown, paired_differences


def _table(values: dict[str, list[float]], seeds=(20, 21)) -> pd.DataFrame:
    rows = []
    for label, per_episode in values.items():
        for k, value in enumerate(per_episode):
            rows.append(dict(label=label, seed=seeds[k % len(seeds)], episode=k // len(seeds), success=value))
    return pd.DataFrame(rows)


def test_the_difference_is_the_mean_of_the_pairs_with_its_ci():
    ref = [0, 0, 1, 0, 1, 0, 0, 1]
    better = [1, 1, 1, 1, 1, 0, 1, 1]  # +1 on 4 episodes of 8, 0 elsewhere
    table = _table({"oracle best fixed (K=1)": ref, "learned": better, "same": ref})
    out = paired_differences(table, "oracle best fixed", "success", reps=2000).set_index("label")
    assert list(out.index) == ["learned", "same"]
    assert out.loc["learned", "diff"] == pytest.approx(np.mean(np.subtract(better, ref))) == 0.5
    assert out.loc["learned", "n"] == 8 and out.loc["learned", "reference_mean"] == pytest.approx(3 / 8)
    assert 0 < out.loc["learned", "low"] < 0.5 < out.loc["learned", "high"] <= 1 and out.loc["learned", "significant"]
    same = out.loc["same"]
    assert (same["diff"], same["low"], same["high"], same["significant"]) == (0, 0, 0, False)
    assert "| learned | 8 | 0.875 | **+0.5 [" in markdown(out.reset_index(), "oracle best fixed", "success")


def test_rows_pair_by_seed_and_episode_not_by_order():
    table = _table({"ref": [0, 1, 0, 1], "other": [1, 1, 0, 1]})
    shuffled = pd.concat([table[table.label == "ref"], table[table.label == "other"].iloc[::-1]])
    out = paired_differences(shuffled, "ref", reps=200)
    assert out["diff"].item() == pytest.approx(0.25)  # the mean alone is the same under any pairing
    # paired by (seed, episode) the differences are [1, 0, 0, 0]; by row order they would be [1, -1, 1, 0]
    assert out["low"].item() == 0 and out["n"].item() == 4


def test_bad_input_raises_typed_errors():
    table = _table({"oracle best fixed": [0, 1], "oracle best fixed again": [1, 1], "other": [1, 1]})
    with pytest.raises(PairingError, match=r"^2 labels start with 'oracle best fixed' \(exactly one must\)"):
        paired_differences(table, "oracle best fixed")
    with pytest.raises(PairingError, match=r"^0 labels start with 'nope'"):
        paired_differences(table, "nope")
    with pytest.raises(OracleError, match=r"^unknown metric 'luck'"):
        paired_differences(table, "other", "luck")
    short = table[~((table.label == "other") & (table.seed == 20))]
    with pytest.raises(PairingError, match=r"^'other' was not evaluated on the reference's episodes$"):
        paired_differences(short, "oracle best fixed again")


def test_cli_prints_the_table_and_rejects_a_missing_folder(tmp_path, capsys):
    _table({"ref": [0, 0], "other": [1, 1]}).to_csv(tmp_path / "metrics.csv", index=False)
    assert main(["paired", "--eval", str(tmp_path), "--reference", "ref", "--reps", "100"]) == 0
    assert "| other | 2 | 1 | **+1 [+1, +1]** |" in capsys.readouterr().out
    assert main(["paired", "--eval", str(tmp_path / "none"), "--reference", "ref"]) == 2
    assert capsys.readouterr().err == f"impedance-gym paired: no {tmp_path / 'none' / 'metrics.csv'}\n"

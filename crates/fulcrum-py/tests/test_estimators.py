"""The estimators on their own: fulcrum.estimate over arrays gives `fulcrum estimate`'s numbers
bit for bit; the classes give the bank's numbers; bad samples are skipped, bad config refused."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

import fulcrum
from conftest import read_csv, run_cli, same_bits


def circle_stream(n: int = 3000, seed: int = 3) -> pd.DataFrame:
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 1e-3
    phase = np.pi * t
    p = np.stack([0.075 * np.cos(phase), 0.075 * np.sin(phase), np.full(n, 0.25)], axis=1)
    fulcrum_point = np.array([0.01, -0.02, 0.0])
    i = fulcrum_point - p + rng.normal(0.0, 5e-4, size=(n, 3))
    df = pd.DataFrame({"t": t, "p_x": p[:, 0], "p_y": p[:, 1], "p_z": p[:, 2],
                       "i_x": i[:, 0], "i_y": i[:, 1], "i_z": i[:, 2]})
    df.loc[100:110, "i_y"] = np.nan  # missing samples
    return df


def test_estimate_equals_the_cli_bit_for_bit(tmp_path, fulcrum_bin):
    df = circle_stream()
    src = tmp_path / "stream.csv"
    # repr() of a float is its shortest round-trip text, as the CLI writes and reads.
    with open(src, "w") as f:
        f.write(",".join(df.columns) + "\n")
        for row in df.itertuples(index=False):
            f.write(",".join("" if np.isnan(v) else repr(float(v)) for v in row) + "\n")
    out = tmp_path / "est.csv"
    cli = run_cli(fulcrum_bin, "estimate", "--input", str(src), "--output", str(out))
    assert cli.returncode == 0, cli.stderr
    assert "skipped 11 rows" in cli.stdout, cli.stdout
    expected = read_csv(out)
    got = fulcrum.estimate(df["t"].to_numpy(), df[["p_x", "p_y", "p_z"]].to_numpy(),
                           df[["i_x", "i_y", "i_z"]].to_numpy())
    assert list(got) == list(expected)
    for name in expected:
        assert same_bits(got[name], expected[name]), name
    # The EKF converged onto the fulcrum.
    assert abs(got["ekf+refined_x"][-1] - 0.01) < 2e-3


def test_the_classes_give_the_banks_numbers():
    df = circle_stream(1500)
    t = df["t"].to_numpy()
    p = df[["p_x", "p_y", "p_z"]].to_numpy()
    i = df[["i_x", "i_y", "i_z"]].to_numpy()
    bank = fulcrum.estimate(t, p, i)
    ekf, dong, refine = fulcrum.Ekf(), fulcrum.DongLeastSquares(buffer_len=20), fulcrum.Refinement()
    outcomes = set()
    for k in range(len(t)):
        outcomes.add(ekf.update(t[k], p[k], i[k]))
        dong.update(t[k], p[k], i[k])
        refined = refine.update(ekf.fulcrum, t[k], p[k], i[k])
    assert outcomes == {"updated", "skipped"}
    assert same_bits(ekf.fulcrum, [bank["ekf_x"][-1], bank["ekf_y"][-1], bank["ekf_z"][-1]])
    assert same_bits(dong.fulcrum, [bank["dong20_x"][-1], bank["dong20_y"][-1], bank["dong20_z"][-1]])
    assert same_bits(refined, [bank[f"ekf+refined_{a}"][-1] for a in "xyz"])
    assert ekf.covariance.shape == (3, 3)
    tip = fulcrum.tip_through_fulcrum(p[-1], ekf.fulcrum, 0.4)
    assert same_bits(tip, [bank[f"tip_ekf_{a}"][-1] for a in "xyz"])


def test_config_dict_and_errors():
    df = circle_stream(500)
    args = (df["t"].to_numpy(), df[["p_x", "p_y", "p_z"]].to_numpy(), df[["i_x", "i_y", "i_z"]].to_numpy())
    got = fulcrum.estimate(*args, config={"dong": [{"buffer_len": 50}], "refine_gain": 0.02})
    assert "dong50_x" in got and "dong20_x" not in got and "ekf_x" in got
    with pytest.raises(ValueError, match="angle_std"):
        fulcrum.Ekf(angle_std=1.0)
    with pytest.raises(ValueError, match="shape"):
        fulcrum.estimate(args[0], args[1][:10], args[2])
    empty = fulcrum.estimate(np.zeros(0), np.zeros((0, 3)), np.zeros((0, 3)))
    assert len(empty["t"]) == 0 and "tip_raw_x" in empty

"""fulcrum.slurm: a sweep submitted as shards through submitit (its local executor, which runs
each task as a process of this machine, as Slurm would on a node) joins into the CSV the CLI
writes on one machine, byte for byte; a shard that fails is named; bad arguments are refused
before anything is submitted. tests/slurm/run does the same on a real Slurm."""

from __future__ import annotations

import pytest

submitit = pytest.importorskip("submitit")

from conftest import SCENES  # noqa: E402
from fulcrum.slurm import ShardFailed, shard_command, submit_sweep  # noqa: E402

SWEEP = ["--set", "body_wall.lateral.stiffness=500,2000", "--seeds", "2", "--duration", "0.5"]


def test_shards_through_submitit_join_into_the_one_machine_csv(tmp_path, fulcrum_bin):
    import subprocess

    args = [str(SCENES / "circle.toml"), *SWEEP]
    one = tmp_path / "one"
    subprocess.run([str(fulcrum_bin), "sweep", *args, "--no-plots", "--out", str(one)],
                   check=True, capture_output=True)
    executor = submitit.AutoExecutor(folder=tmp_path / "submitit", cluster="local")
    executor.update_parameters(timeout_min=10)
    jobs = submit_sweep(args, shards=3, out=tmp_path / "sharded", fulcrum=str(fulcrum_bin),
                        executor=executor)
    merged = jobs.merge()
    assert [p.name for p in jobs.shard_files()] == [
        f"circle-shard-{k}-of-3.csv" for k in (1, 2, 3)]
    assert merged.read_bytes() == (one / "circle.csv").read_bytes()


def test_a_failing_shard_is_named(tmp_path, fulcrum_bin):
    executor = submitit.AutoExecutor(folder=tmp_path / "submitit", cluster="local")
    executor.update_parameters(timeout_min=10)
    bad = [str(SCENES / "circle.toml"), "--set", "body_wall.lateral.stiffness=-5"]
    jobs = submit_sweep(bad, shards=2, out=tmp_path / "bad", fulcrum=str(fulcrum_bin),
                        executor=executor)
    with pytest.raises(ShardFailed, match=r"shard 1/2.*stiffness"):
        jobs.merge()


def test_bad_arguments_are_refused_before_submitting():
    with pytest.raises(ValueError, match="shards"):
        shard_command("fulcrum", [], 1, 0, "out")
    with pytest.raises(ValueError, match="index"):
        shard_command("fulcrum", [], 3, 2, "out")
    with pytest.raises(ValueError, match="--shard"):
        shard_command("fulcrum", ["scene.toml", "--shard", "1/2"], 1, 2, "out")
    assert shard_command("fulcrum", ["s.toml"], 2, 3, "o") == [
        "fulcrum", "sweep", "s.toml", "--shard", "2/3", "--resume", "--no-plots", "--threads", "1",
        "--out", "o"]

"""Sweeps on a Slurm cluster from Python (a notebook), with submitit.

``pip install "./crates/fulcrum-py[slurm]"`` brings submitit. The shards are the CLI's
``fulcrum sweep … --shard K/N --resume`` (one job-array task each, so a requeued task keeps its
finished runs), and the join is ``fulcrum sweep-merge``: the CSV one machine would write, byte for
byte. The job scripts in ``crates/fulcrum-cli/slurm/`` do the same from a shell::

    from fulcrum.slurm import submit_sweep
    jobs = submit_sweep(["scenes/circle.toml", "--set", "body_wall.lateral.stiffness=200,2000",
                         "--seeds", "20"], shards=8, out="out/sweep",
                        slurm_partition="short", timeout_min=60)
    csv = jobs.merge()          # waits for every shard, then joins them: out/sweep/merged.csv

``executor`` takes any submitit executor: ``submitit.AutoExecutor(folder, cluster="local")``
runs the shards as local processes (how the tests try it without a cluster).
"""

from __future__ import annotations

import os
import re
import subprocess
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

__all__ = ["ShardFailed", "SweepJobs", "submit_sweep", "shard_command"]

_SHARD_CSV = re.compile(r"-shard-(\d+)-of-(\d+)\.csv$")


class ShardFailed(RuntimeError):
    """A shard's `fulcrum sweep` did not finish: its exit code and the end of its stderr."""


def shard_command(fulcrum: str, sweep_args: Sequence[str], index: int, count: int,
                  out: str | os.PathLike[str], threads: int = 1) -> list[str]:
    """The command of shard ``index`` (1-based) of ``count``."""
    if not (isinstance(count, int) and count >= 1):
        raise ValueError(f"shards = {count!r}: a whole number ≥ 1")
    if not (isinstance(index, int) and 1 <= index <= count):
        raise ValueError(f"shard index = {index!r}: in [1, {count}]")
    for a in sweep_args:
        if a in ("--shard", "--out", "--resume", "--overwrite", "--no-plots", "--threads") or a.startswith(
                ("--shard=", "--out=", "--threads=")):
            raise ValueError(f"sweep argument {a!r}: submit_sweep sets --shard, --out, --resume, "
                             "--no-plots and --threads itself")
    return [fulcrum, "sweep", *map(str, sweep_args), "--shard", f"{index}/{count}", "--resume",
            "--no-plots", "--threads", str(threads), "--out", str(out)]


def _run_shard(command: list[str]) -> None:
    """One task: runs the shard, or raises ShardFailed (the shard CSVs are found in ``out``)."""
    done = subprocess.run(command, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        tail = "\n".join(done.stderr.strip().splitlines()[-5:])
        shard = command[command.index("--shard") + 1]
        raise ShardFailed(f"shard {shard}: fulcrum sweep exited {done.returncode}: {tail}")


@dataclass
class SweepJobs:
    """The submitted shards of one sweep (``jobs[k - 1]`` is shard k)."""

    jobs: list[Any]
    out: Path
    count: int
    fulcrum: str = "fulcrum"
    #: The shard (1-based) of each job.
    indices: list[int] = field(default_factory=list)
    merged: Path | None = field(default=None)

    def wait(self) -> list[Path]:
        """Waits for every shard; raises ShardFailed naming the first shard that failed (the
        others keep running; resubmit that shard with submit_sweep(..., only=[k]))."""
        for k, job in zip(self.indices or range(1, len(self.jobs) + 1), self.jobs):
            try:
                job.result()
            except Exception as e:  # submitit wraps the task's exception
                raise ShardFailed(f"shard {k}/{self.count} (job {job.job_id}): {e}") from e
        return self.shard_files()

    def shard_files(self) -> list[Path]:
        """The shard CSVs of this sweep in ``out``."""
        found = []
        for p in sorted(self.out.glob("*-shard-*-of-*.csv")):
            m = _SHARD_CSV.search(p.name)
            if m and int(m.group(2)) == self.count:
                found.append(p)
        return found

    def merge(self, output: str | os.PathLike[str] | None = None) -> Path:
        """Waits for the shards, then joins them with ``fulcrum sweep-merge`` (which refuses a
        missing or cut run, naming it). Returns the merged CSV (default ``out/merged.csv``)."""
        shards = self.wait()
        target = Path(output) if output is not None else self.out / "merged.csv"
        done = subprocess.run([self.fulcrum, "sweep-merge", *map(str, shards), "--output",
                               str(target), "--no-plots"], capture_output=True, text=True,
                              check=False)
        if done.returncode != 0:
            raise ShardFailed(f"fulcrum sweep-merge exited {done.returncode}: "
                              f"{done.stderr.strip()}")
        self.merged = target
        return target


def submit_sweep(sweep_args: Sequence[str], shards: int, out: str | os.PathLike[str], *,
                 fulcrum: str | None = None, executor: Any = None,
                 only: Sequence[int] | None = None, threads: int = 1,
                 **slurm_parameters: Any) -> SweepJobs:
    """Submits ``fulcrum sweep SWEEP_ARGS`` as ``shards`` tasks of one Slurm job array.

    ``sweep_args`` are the CLI's (scene or ``--config``, ``--set``, ``--seeds``, ``--duration``);
    ``out`` is shared by the shards (give absolute paths where jobs start elsewhere). ``fulcrum``
    is the binary (default: ``$FULCRUM``, as for the job scripts, or ``$FULCRUM_BIN``, else
    ``fulcrum`` on PATH). ``executor`` defaults to
    ``submitit.AutoExecutor(folder=out/"submitit")`` with ``slurm_parameters`` (e.g.
    ``slurm_partition``, ``timeout_min``) and one CPU per task; ``only`` resubmits some shards.
    """
    binary = fulcrum or os.environ.get("FULCRUM") or os.environ.get("FULCRUM_BIN", "fulcrum")
    if not (isinstance(shards, int) and shards >= 1):
        raise ValueError(f"shards = {shards!r}: a whole number ≥ 1")
    out_dir = Path(out).absolute()
    indices = list(range(1, shards + 1)) if only is None else sorted(set(only))
    commands = [shard_command(binary, sweep_args, k, shards, out_dir, threads) for k in indices]
    out_dir.mkdir(parents=True, exist_ok=True)
    if executor is None:
        try:
            import submitit
        except ImportError as e:  # an optional extra
            raise ImportError('submit_sweep needs submitit: pip install "./crates/fulcrum-py[slurm]"') from e
        executor = submitit.AutoExecutor(folder=out_dir / "submitit")
        executor.update_parameters(cpus_per_task=threads, slurm_array_parallelism=shards,
                                   **slurm_parameters)
    elif slurm_parameters:
        executor.update_parameters(**slurm_parameters)
    jobs = executor.map_array(_run_shard, commands)
    return SweepJobs(jobs=list(jobs), out=out_dir, count=shards, fulcrum=binary, indices=indices)

"""Training from Python: the Rust trainer (the code ``limbs train`` runs, on a thread of its
own), its updates streamed as they are logged.

``limbs.train(...)`` trains and returns the model; ``limbs.Training(...)`` is the same run as
an iterator of its updates, for a notebook's live plot or a tuner's report::

    with limbs.Training("standup/dgn", seed=3, total_steps=200_000, out="runs/dgn-s3") as run:
        for row in run:
            print(row["global_step"], row["episodic_normalized_score"], row["eval"])
    model = run.model

A run stopped by Ctrl-C (``KeyboardInterrupt``, while waiting for an update or anywhere in the
``with`` block) ends its update under way and writes a checkpoint first; ``limbs.train(resume="runs/dgn-s3")`` or ``limbs train --resume runs/dgn-s3``
continues it exactly, to the same bits an uninterrupted run ends with.
"""

from __future__ import annotations

import os
import pathlib
from typing import Any, Callable, Dict, Iterator, Optional, Sequence

from . import _limbs
from .shipped import configs_dir, models_dir

#: One update's row: the keys of ``metrics.jsonl`` (``global_step``, ``update``, ``sps``,
#: ``episodic_score``, ``policy_loss``, ...), plus ``"eval"``: the periodic evaluation's row
#: (``score_mean``, ``normalized_mean``, ...) when the update ended with one, else ``None``.
Metrics = Dict[str, Any]


class Training:
    """A training run under way, as ``limbs train`` makes it (the same config, seed and
    overrides give the same weights, bit for bit).

    ``config``: a TOML path, a shipped config's name (``"standup/dgn"``; ``limbs.configs()``
    lists them) or ``None`` for the short stand-up demo. ``overrides``: ``KEY=VALUE`` strings
    as ``limbs train --set`` takes them; ``total_steps`` adds ``total_steps=N`` after them.
    ``out``: the run folder (default ``runs/<the config's name>``); ``overwrite`` replaces a
    run already there. ``resume``: a run folder to continue from its checkpoint instead (no
    other option then). ``stop_after_updates``: stop with a checkpoint once the run has done
    that many updates in all.
    """

    def __init__(
        self,
        config: Optional[str] = None,
        *,
        seed: Optional[int] = None,
        total_steps: Optional[int] = None,
        overrides: Sequence[str] = (),
        out: Optional[str] = None,
        overwrite: bool = False,
        resume: Optional[str] = None,
        stop_after_updates: Optional[int] = None,
    ) -> None:
        sets = [str(o) for o in overrides]
        if total_steps is not None:
            sets.append(f"total_steps={int(total_steps)}")
        runs_dir, name = "runs", None
        if out is not None:
            folder = pathlib.Path(out)
            runs_dir, name = str(folder.parent), folder.name
        call = ", ".join(
            f"{k}={v!r}"
            for k, v in (("config", config), ("seed", seed), ("overrides", sets), ("out", out), ("resume", resume))
            if v
        )
        self._run = _limbs.Training(
            None if config is None else os.fspath(config),
            sets,
            seed,
            name,
            runs_dir,
            None if resume is None else os.fspath(resume),
            overwrite,
            stop_after_updates,
            f"limbs.train({call})",
            str(models_dir()),
            str(configs_dir()),
        )

    def __iter__(self) -> Iterator[Metrics]:
        return self

    def __next__(self) -> Metrics:
        try:
            return next(self._run)
        except KeyboardInterrupt:
            self.stop()
            raise

    def __enter__(self) -> "Training":
        return self

    def __exit__(self, kind, value, traceback) -> bool:
        """Leaving the block by an exception (a Ctrl-C in the loop's body among them) stops
        the run with a checkpoint; leaving it early otherwise stops it too."""
        if not self.finished:
            self.stop()
        return False

    def stop(self) -> None:
        """Stops the run at the end of the update under way, with a checkpoint."""
        self._run.stop()

    def wait(self, callback: Optional[Callable[[Metrics], Any]] = None) -> "Training":
        """Runs to the end, calling ``callback`` with each update's row. A ``KeyboardInterrupt``
        (Ctrl-C, or raised by ``callback``) stops the run with a checkpoint, then goes on."""
        try:
            for row in self:
                if callback is not None:
                    callback(row)
        except KeyboardInterrupt:
            self.stop()
            raise
        return self

    @property
    def finished(self) -> bool:
        """Whether the run has ended."""
        return self._run.finished

    @property
    def summary(self) -> Optional[Dict[str, Any]]:
        """What the ended run reports (``dir``, ``global_step``, ``elapsed_s``, ``final_eval``,
        ``stopped_early``, ``already_finished``); ``None`` until it ends."""
        return self._run.summary

    @property
    def dir(self) -> pathlib.Path:
        """The run folder (once the run has ended)."""
        s = self.summary
        if s is None:
            raise RuntimeError("the run has not ended: iterate it (or call wait()) first")
        return pathlib.Path(s["dir"])

    @property
    def model(self) -> "_limbs.Model":
        """The trained model (``final.safetensors``; a stopped run's latest checkpoint)."""
        from .model import load_model

        return load_model(str(self.dir))


def train(
    config: Optional[str] = None,
    *,
    seed: Optional[int] = None,
    total_steps: Optional[int] = None,
    overrides: Sequence[str] = (),
    out: Optional[str] = None,
    overwrite: bool = False,
    resume: Optional[str] = None,
    stop_after_updates: Optional[int] = None,
    callback: Optional[Callable[[Metrics], Any]] = None,
) -> "_limbs.Model":
    """Trains as ``limbs train`` does (see :class:`Training` for the options) and returns the
    trained model; ``callback`` gets each update's row as it is logged (what a notebook plots
    and ``ray.tune.report`` takes). Ctrl-C stops the run with a checkpoint that ``resume``
    continues exactly, then raises ``KeyboardInterrupt``."""
    run = Training(
        config,
        seed=seed,
        total_steps=total_steps,
        overrides=overrides,
        out=out,
        overwrite=overwrite,
        resume=resume,
        stop_after_updates=stop_after_updates,
    )
    return run.wait(callback).model

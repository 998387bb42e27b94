"""What the package ships besides the code: the trained models of ``models/`` (each run
folder's ``final.safetensors`` and ``config.toml``), the training configs of ``configs/``
and the sweep files of ``sweeps/``, found by name from any directory."""

from __future__ import annotations

import pathlib
from typing import List

_HERE = pathlib.Path(__file__).resolve().parent


def models_dir() -> pathlib.Path:
    """Root of the shipped models tree (``<task>/<method>/seed<k>/``, and
    ``limb-count/<task>/limbs<n>/``)."""
    return _HERE / "models"


def configs_dir() -> pathlib.Path:
    """Root of the shipped training configs (``<task>/<method>.toml``, ``demo.toml``)."""
    return _HERE / "configs"


def sweeps_dir() -> pathlib.Path:
    """Folder of the shipped sweep files (``demo.toml``, ...)."""
    return _HERE / "sweeps"


def models() -> List[str]:
    """Names of the shipped models, sorted (``"standup/dgn/seed0"``, ...): what
    :func:`limbs.load_model` and ``limbs eval --model`` take."""
    root = models_dir()
    return sorted(p.parent.relative_to(root).as_posix() for p in root.glob("**/final.safetensors"))


def configs() -> List[str]:
    """Names of the shipped training configs, sorted (``"standup/dgn"``, ...): what
    :func:`limbs.train` and ``limbs train --config`` take."""
    root = configs_dir()
    return sorted(p.relative_to(root).with_suffix("").as_posix() for p in root.glob("**/*.toml"))


def model_path(name: str) -> pathlib.Path:
    """The path of a model: ``name`` itself when it exists, else the shipped model of that
    name; :class:`FileNotFoundError` naming the shipped ones otherwise."""
    given = pathlib.Path(name)
    if given.exists():
        return given
    shipped = models_dir() / name
    if not given.is_absolute() and (shipped / "final.safetensors").is_file():
        return shipped
    raise FileNotFoundError(
        f"no model `{name}`: not a path, and not a shipped model (limbs.models() lists them: "
        f"{', '.join(models()[:4])}, ...)"
    )

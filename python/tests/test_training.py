"""Training, evaluation and recording from Python: the Rust trainer's bits, a run stopped by
Ctrl-C and resumed to the same end, and ``model.evaluate`` / ``model.record`` equal to
``limbs eval`` / ``limbs record``."""

from __future__ import annotations

import _thread
import json
import pathlib
import signal
import subprocess
import threading

import numpy as np
import pytest

import limbs
from limbs.reference import read_safetensors

# Four PPO updates of a small rollout (the demo's config otherwise), a short evaluation after
# the second and the last.
TINY = [
    "env.num_envs=4",
    "ppo.steps_per_update=512",
    "eval.every_updates=2",
    "eval.episodes=2",
    "eval.steps=40",
    "checkpoint_every=1",
]


def tensors(path: pathlib.Path) -> dict:
    return read_safetensors(str(path))[0]


def assert_same_weights(a: pathlib.Path, b: pathlib.Path) -> None:
    ta, tb = tensors(a), tensors(b)
    assert sorted(ta) == sorted(tb)
    for k in ta:
        assert ta[k].dtype == tb[k].dtype and np.array_equal(ta[k], tb[k]), k


def test_train_from_python_gives_the_bits_of_limbs_train(tmp_path, limbs_bin):
    rows = []
    model = limbs.train(seed=7, total_steps=2048, overrides=TINY, out=str(tmp_path / "py"), callback=rows.append)
    assert isinstance(model, limbs.Model) and model.method == "dgn"
    cli = ["--set", *[x for o in TINY for x in (o, "--set")][:-1], "--set", "total_steps=2048"]
    subprocess.run([limbs_bin, "train", *cli, "--seed", "7", "--name", "cli", "--runs-dir", str(tmp_path), "--quiet"],
                   check=True, capture_output=True)
    assert_same_weights(tmp_path / "py" / "final.safetensors", tmp_path / "cli" / "final.safetensors")
    logged = [json.loads(line) for line in (tmp_path / "cli" / "metrics.jsonl").read_text().splitlines()]
    # Each update streamed once, in order, with the row the log holds (its clock apart).
    assert [r["update"] for r in rows] == [1, 2, 3, 4]
    for streamed, row in zip(rows, logged):
        assert {k: v for k, v in streamed.items() if k not in ("sps", "eval")} == {
            k: v for k, v in row.items() if k != "sps"
        }
    evals = [json.loads(line) for line in (tmp_path / "cli" / "eval.jsonl").read_text().splitlines()]
    assert [r["eval"] for r in rows if r["eval"] is not None] == evals
    assert rows[1]["eval"] is not None and rows[0]["eval"] is None


def test_a_run_stopped_by_ctrl_c_resumes_to_the_uninterrupted_bits(tmp_path):
    # Python's own Ctrl-C handler (Ray Tune, run earlier in this process, leaves its own).
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        stopped_and_resumed(tmp_path)
    finally:
        signal.signal(signal.SIGINT, previous)


def stopped_and_resumed(tmp_path):
    longer = TINY + ["total_steps=4096"]
    limbs.train(seed=3, overrides=longer, out=str(tmp_path / "whole"))
    seen = []
    with pytest.raises(KeyboardInterrupt):
        with limbs.Training(seed=3, overrides=longer, out=str(tmp_path / "cut")) as run:
            for row in run:
                seen.append(row["update"])
                if len(seen) == 2:
                    # A Ctrl-C arriving from outside while the run goes on.
                    threading.Timer(0.01, _thread.interrupt_main).start()
    assert run.summary["stopped_early"] and run.summary["global_step"] < 4096
    assert (tmp_path / "cut" / "checkpoint.safetensors").is_file()
    assert not (tmp_path / "cut" / "final.safetensors").exists()
    model = limbs.train(resume=str(tmp_path / "cut"))
    assert model.method == "dgn"
    assert_same_weights(tmp_path / "whole" / "final.safetensors", tmp_path / "cut" / "final.safetensors")


def test_training_refuses_bad_input_with_the_field_named(tmp_path):
    with pytest.raises(ValueError, match="ppo.lr"):
        limbs.train(overrides=["ppo.lr=-1"], out=str(tmp_path / "bad"))
    with pytest.raises(ValueError, match="resume"):
        limbs.train(seed=1, resume=str(tmp_path / "bad"))
    with pytest.raises(ValueError, match="(?i)no such"):
        limbs.train(config="no/such/config", out=str(tmp_path / "x"))


def test_evaluate_equals_limbs_eval(tmp_path, limbs_bin):
    model = limbs.load_model("standup/dgn/seed0")
    ours = model.evaluate(episodes=3, steps=60, seed=5)
    out = tmp_path / "eval.json"
    subprocess.run([limbs_bin, "eval", "--model", model.path, "--episodes", "3", "--steps", "60", "--seed", "5",
                    "--deterministic", "--out", str(out)], check=True, capture_output=True)
    theirs = json.loads(out.read_text())
    assert ours["scores"] == theirs["scores"] and ours["score_mean"] == theirs["score_mean"]
    assert ours["deterministic"] is True and ours["method"] == "dgn"
    sampled = model.evaluate(episodes=3, steps=60, seed=5, deterministic=False)
    assert sampled["deterministic"] is False and sampled["scores"] != ours["scores"]


def test_record_displays_inline_and_renders(tmp_path, limbs_bin):
    model = limbs.load_model("standup/dgn/seed0")
    rec = model.record(str(tmp_path / "ep.json"), seed=2, steps=40)
    assert isinstance(rec, limbs.Recording)
    subprocess.run([limbs_bin, "record", "--model", model.path, "--seed", "2", "--steps", "40", "--deterministic",
                    "--out", str(tmp_path / "cli.json")], check=True, capture_output=True)
    ours, theirs = json.loads(rec.path.read_text()), json.loads((tmp_path / "cli.json").read_text())
    assert ours["frames"] == theirs["frames"]
    page = rec.html()
    assert page.lower().startswith("<!doctype html>") and "three" in page.lower()
    inline = rec._repr_html_()
    assert inline.startswith("<iframe srcdoc=") and "<script" not in inline  # escaped into srcdoc
    png = rec.render(tmp_path / "frame.png", width=64, height=48, supersample=1, start=10)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    gif = rec.render(tmp_path / "ep.gif", width=64, height=48, supersample=1, every=10)
    assert gif.read_bytes()[:6] == b"GIF89a"
    with pytest.raises(ValueError, match="width"):
        rec.render(tmp_path / "bad.gif", width=1)
    assert model.record(str(tmp_path / "page.html"), steps=5) is None and (tmp_path / "page.html").is_file()

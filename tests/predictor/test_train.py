"""Progressive training: losses fall, stages resume exactly, checkpoints load safely."""

import json
import pickle

import pytest
import torch

from egoman_robot.errors import EgomanError
from egoman_robot.predictor.checkpoint import load_predictor
from egoman_robot.predictor.config import PredictorConfig, SmallBackboneConfig, TrainConfig
from egoman_robot.predictor.train import new_model, train

CONFIG = PredictorConfig(backbone=SmallBackboneConfig(image_size=32, channels=(16, 32), hidden_dim=64, layers=2),
                         head_hidden=64)
QUIET = dict(log=lambda *a: None)


def _cfg(**steps):
    return TrainConfig(stages=tuple(steps), steps=steps, batch_size=16, log_every=5, val_every=1000,
                       checkpoint_every=1000)


def _log(run):
    return [json.loads(line) for line in (run / "loss_log.jsonl").read_text().splitlines()]


def test_every_stage_lowers_its_loss(encoded, tmp_path):
    model = new_model(CONFIG)
    summary = train(model, encoded, tmp_path, _cfg(reason=60, motion=60, joint=10, **{"fm-base": 60}), **QUIET)
    for stage in ("reason", "motion", "fm-base"):
        entries = [e for e in _log(tmp_path) if e["stage"] == stage]
        assert entries[-1]["loss"] < 0.8 * entries[0]["loss"], (stage, entries[0]["loss"], entries[-1]["loss"])
    assert summary["stages"]["joint"]["steps"] == 10
    loaded = load_predictor(tmp_path / "predictor.pt")
    for (k, a), b in zip(model.state_dict().items(), loaded.state_dict().values()):
        assert torch.allclose(a.float(), b.float(), atol=2e-3 * (1 + a.abs().max())), k  # stored as float16


def test_an_interrupted_stage_resumes_bit_for_bit(encoded, tmp_path):
    straight = new_model(CONFIG)
    train(straight, encoded, tmp_path / "straight", _cfg(reason=12), **QUIET)

    def stop_at_7(stage, step, total, info):
        if step == 7:
            raise KeyboardInterrupt

    run = tmp_path / "interrupted"
    with pytest.raises(EgomanError, match="step 7/12.*resume"):
        train(new_model(CONFIG), encoded, run, _cfg(reason=12), progress=stop_at_7, **QUIET)
    with pytest.raises(EgomanError, match="unfinished"):
        train(new_model(CONFIG), encoded, run, _cfg(reason=12), **QUIET)
    resumed = new_model(CONFIG, seed=7)  # different init: what the stage trains must come from the checkpoint
    train(resumed, encoded, run, _cfg(reason=12), resume=True, **QUIET)
    for (k, a), b in zip(straight.state_dict().items(), resumed.state_dict().values()):
        if k.startswith("reasoning."):
            assert torch.equal(a, b), k
        elif k.endswith("proj.weight"):  # a stage file never overrides modules it does not train
            assert not torch.equal(a, b), k
    steps = [e["step"] for e in _log(run)]
    assert steps == sorted(set(steps))  # no step logged twice


def test_a_finished_stage_is_skipped_and_its_weights_reused(encoded, tmp_path):
    first = new_model(CONFIG)
    train(first, encoded, tmp_path, _cfg(reason=5), **QUIET)
    second = new_model(CONFIG, seed=3)
    summary = train(second, encoded, tmp_path, _cfg(reason=5), **QUIET)
    assert summary["stages"]["reason"]["skipped"]
    assert torch.equal(first.reasoning.start_head.xyz[0].weight, second.reasoning.start_head.xyz[0].weight)


class _Boom:
    def __reduce__(self):
        return (exec, ("open('PWNED', 'w').write('x')",))


def test_checkpoints_never_run_code(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    evil = tmp_path / "predictor.pt"
    torch.save({"format": "egoman-robot-predictor/1", "weights": _Boom()}, evil)
    with pytest.raises(EgomanError, match="cannot read checkpoint"):
        load_predictor(evil)
    assert not (tmp_path / "PWNED").exists()
    (tmp_path / "junk.pt").write_bytes(pickle.dumps([1, 2]))
    with pytest.raises(EgomanError):
        load_predictor(tmp_path / "junk.pt")
    with pytest.raises(EgomanError, match="does not exist"):
        load_predictor(tmp_path / "missing.pt")

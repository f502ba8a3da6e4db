"""A predictor checkpoint is checked before its weights are loaded: its types, its configuration's
values against the ceilings, the configured model built within an element budget and its weights'
keys and shapes compared with it. Each refusal is one line naming the bad key or value."""

import copy
import re
import subprocess
import sys

import pytest
import torch

from egoman_robot.errors import EgomanError
from egoman_robot.predictor import checkpoint as ck
from egoman_robot.predictor.predict import ASSET_CHECKPOINT


@pytest.fixture(scope="module")
def shipped() -> dict:
    return torch.load(ASSET_CHECKPOINT, map_location="cpu", weights_only=True)


def _save(tmp_path, obj) -> str:
    path = tmp_path / "predictor.pt"
    torch.save(obj, path)
    return path


def _edited(shipped, edit):
    ckpt = copy.deepcopy(shipped)
    edit(ckpt)
    return ckpt


@pytest.mark.parametrize(("edit", "message"), [
    (lambda c: c.update(weights="weights.bin"), r"'weights' must be a state dict of tensors, not a str"),
    (lambda c: c.update(weights={}), "not an empty mapping"),
    (lambda c: c.update(config=[1, 2]), "'config' must be a mapping, not list"),
    (lambda c: c["weights"].update({"motion.x": [1.0]}), "'weights' entry 'motion.x' is a list, not a tensor"),
    (lambda c: c["config"]["backbone"].update(hidden_dim=1 << 20), r"backbone\.hidden_dim is 1048576, must be within 0\.\.65536"),
    (lambda c: c["config"]["motion"].update(num_encoder_layers=10_000),
     r"motion\.num_encoder_layers is 10000, must be within 0\.\.64"),
    (lambda c: c["config"]["motion"].update(dropout=float("nan")), r"motion\.dropout is nan"),
    (lambda c: c["config"].update(head_hidden="128"), "head_hidden is the string '128', not a number"),
    (lambda c: c["config"]["backbone"].update(hidden_dim=256), r"weight '.*' has shape .*, its configuration gives"),
    (lambda c: c["weights"].pop("motion.out_xyz.weight", None) or c["weights"].pop(next(iter(c["weights"]))),
     "missing, e.g."),
    (lambda c: c["weights"].update({"extra.weight": torch.zeros(2)}), "unexpected key 'extra.weight'"),
    (lambda c: c["weights"][next(iter(c["weights"]))].view(-1).__setitem__(0, float("nan")), "contains NaN or inf"),
    (lambda c: c.update(training="yesterday"), "'training' must be a mapping"),
    (lambda c: c["weights"].update({k: v.to(torch.complex64) for k, v in list(c["weights"].items())[:1]}), "is complex"),
    (lambda c: c["weights"].update({k: v.long() for k, v in list(c["weights"].items())[:1]}),
     "is torch.int64, its configuration gives"),
    (lambda c: c["config"].update(qwen_path=1e-320), "qwen_path must be a string or null, not 1e-320"),
    (lambda c: c["config"].update(qwen_path="/no/such/qwen"), "Qwen-VL backbone folder '/no/such/qwen' does not exist"),
    (lambda c: c["weights"].update({"motion.big": torch.zeros(1, dtype=torch.bool).expand(2**40)}),
     r"weight 'motion\.big' claims 1,099,511,627,776 elements on a storage of 1 \(an expanded view"),
])
def test_bad_checkpoints_are_refused_in_one_line(tmp_path, shipped, edit, message):
    path = _save(tmp_path, _edited(shipped, edit))
    with pytest.raises(EgomanError, match=message) as info:
        ck.load_predictor(path)
    assert "\n" not in str(info.value)


def test_an_empty_or_foreign_checkpoint_is_refused(tmp_path):
    for obj, message in (({}, "not a predictor checkpoint"), ([1, 2], "not an egoman-robot checkpoint"),
                         (torch.zeros(3), "not an egoman-robot checkpoint")):
        with pytest.raises(EgomanError, match=message):
            ck.load_predictor(_save(tmp_path, obj))


def test_an_enormous_configuration_is_refused_before_it_allocates(tmp_path, shipped):
    """Widths within the ceilings that do not match the weights (a 60000-wide motion expert, 14 GB
    a layer): refused by the build's element budget, without the process growing."""
    ckpt = _edited(shipped, lambda c: c["config"]["motion"].update(ffn_dim=60_000, hidden_dim=60_000, nhead=4))
    path = _save(tmp_path, ckpt)
    # A fresh process, so that its peak memory is this load's, not an earlier test's.
    script = ("import resource, sys\n"
              "from egoman_robot.errors import EgomanError\n"
              "from egoman_robot.predictor.checkpoint import load_predictor\n"
              "before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss\n"
              "try:\n    load_predictor(sys.argv[1])\nexcept EgomanError as e:\n    print(e)\n"
              "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - before)\n")
    run = subprocess.run([sys.executable, "-c", script, str(path)], capture_output=True, text=True, timeout=120)
    refusal, growth_kib = run.stdout.strip().splitlines()
    assert re.search(r"far larger than its weights: building it needs more than [\d,]+ tensor", refusal), run.stdout + run.stderr
    assert int(growth_kib) < 500_000


def test_a_mismatch_within_the_budget_is_refused_by_its_shapes(tmp_path, shipped):
    """A configuration near the weights' size is built and compared weight by weight."""
    path = _save(tmp_path, _edited(shipped, lambda c: c["config"]["motion"].update(ffn_dim=2 * c["config"]["motion"]["ffn_dim"])))
    with pytest.raises(EgomanError, match=r"weight 'motion\..*' has shape"):
        ck.load_predictor(path)


def test_the_shipped_checkpoint_passes_the_checks():
    model = ck.load_predictor(ASSET_CHECKPOINT)
    assert model.training_info["data"]["train_records"] >= 1000


def test_weights_viewing_one_storage_count_once_in_the_budget():
    """The budget follows the bytes the file carries: aliases of one weight add nothing."""
    w = torch.zeros(6, 5)
    assert ck._stored_elements({"a": w, "b": w.view(-1), "c": w[1:], "d": torch.zeros(7)}) == 30 + 7

"""Inference runtimes: the choice, the OpenVINO export's cache and checks, the fallback."""

from __future__ import annotations

import json
import logging
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from policy_helpers import fake_embeddings, observation, tiny_config

from services.policy.checkpoint import save_checkpoint
from services.policy.errors import PolicyConfigError
from services.policy.inference import Policy
from services.policy.modeling.act import BiVLAModel
from services.policy.processing import NormStats
from services.policy.runtime.backends import (
    BF16_TOL,
    COMPILED_CACHE,
    EQUIVALENCE_TOL,
    OpenVinoRuntime,
    TorchRuntime,
    compiled_batch,
    open_runtime,
)
from services.policy.runtime.export import (
    MANIFEST,
    ExportError,
    ExportKey,
    ExportMismatch,
    build_export,
    check_manifest,
    config_digest,
    default_cache_root,
    import_openvino,
)

ROOT = Path(__file__).resolve().parents[3]
STATS = NormStats(np.zeros(15), np.ones(15), np.linspace(-1, 1, 15), np.full(15, 0.5))


def _checkpoint(folder: Path, seed: int = 0, **changes) -> Path:
    torch.manual_seed(seed)
    config = tiny_config(**changes)
    model = BiVLAModel(config)
    if config.use_language:  # FiLM starts at zero (the identity): make it matter
        with torch.no_grad():
            model.film.proj.weight.normal_(0, 0.1)
    save_checkpoint(folder, model, config, STATS, step=0)
    return folder


def _observation():
    return observation(fake_embeddings(["put ball upward"])["put ball upward"], "fake")


pytestmark = pytest.mark.slow  # each OpenVINO conversion takes seconds


@pytest.fixture(scope="module")
def cache(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Exports shared by the tests that leave them intact (same seed, same weights, same one)."""
    return tmp_path_factory.mktemp("cache")


@pytest.fixture()
def own_cache(tmp_path: Path) -> Path:
    """A cache of the test's own, for the tests that tamper with an export."""
    return tmp_path / "cache"


def test_openvino_gives_the_torch_chunk(tmp_path: Path, cache: Path) -> None:
    folder = _checkpoint(tmp_path / "ckpt")
    fast = Policy.load(folder, runtime="openvino", cache_root=cache)
    eager = Policy.load(folder, runtime="torch")
    assert isinstance(fast.runtime, OpenVinoRuntime) and isinstance(eager.runtime, TorchRuntime)
    obs = _observation()
    normalised = (fast.predict(obs).actions - eager.predict(obs).actions) / STATS.action_std
    assert np.abs(normalised).max() < EQUIVALENCE_TOL
    assert not np.allclose(fast.predict(obs).actions, 0.0)


def test_a_batch_gives_each_observation_its_own_chunk(tmp_path: Path, cache: Path) -> None:
    policy = Policy.load(_checkpoint(tmp_path / "ckpt"), runtime="openvino", cache_root=cache)
    first, other = _observation(), _observation()
    other = other.replace(follower=other.follower * 0.5)
    alone = [policy.predict(first).actions, policy.predict(other).actions]
    together = [c.actions for c in policy.predict_many([first, other])]
    np.testing.assert_allclose(together[0], alone[0], atol=1e-6)
    np.testing.assert_allclose(together[1], alone[1], atol=1e-6)
    assert not np.allclose(together[0], together[1])


def test_odd_batches_run_padded_to_a_compiled_size_with_the_same_rows(
    tmp_path: Path, cache: Path
) -> None:
    from services.policy.runtime.export import example_inputs

    assert [compiled_batch(n) for n in (1, 2, 3, 4, 5, 8, 9)] == [1, 2, 4, 4, 8, 8, 16]
    policy = Policy.load(_checkpoint(tmp_path / "ckpt"), runtime="openvino", cache_root=cache)
    state, images, text = (a.numpy() for a in example_inputs(policy.config, batch=4, seed=2))
    four = policy.runtime.run(state, images, text)
    three = policy.runtime.run(state[:3], images[:3], text[:3])  # run as 4, the last row again
    assert three.shape[0] == 3 and np.array_equal(three, four[:3])
    from services.policy.runtime import backends

    assert {key[2] for key in backends._COMPILED} <= {1, 2, 4, 8, 16}  # no model for 3 rows


def test_bi_act_exports_without_a_text_input(tmp_path: Path, cache: Path) -> None:
    folder = _checkpoint(tmp_path / "ckpt", variant="bi-act", encoder=None, text_dim=0)
    fast = Policy.load(folder, runtime="openvino", cache_root=cache)
    eager = Policy.load(folder, runtime="torch")
    obs = observation()
    np.testing.assert_allclose(fast.predict(obs).actions, eager.predict(obs).actions, atol=1e-4)


def test_the_export_is_cached_by_the_weights_hash(tmp_path: Path, own_cache: Path) -> None:
    cache = own_cache
    folder = _checkpoint(tmp_path / "ckpt")
    first = Policy.load(folder, runtime="openvino", cache_root=cache)
    manifest = json.loads((first.runtime.folder / MANIFEST).read_text())
    assert manifest["weights_sha256"] == first.weights_sha256
    assert first.runtime.folder.name.startswith(first.weights_sha256[:16])
    stamp = (first.runtime.folder / "model.xml").stat().st_mtime_ns
    second = Policy.load(folder, runtime="openvino", cache_root=cache)
    assert second.runtime.folder == first.runtime.folder
    assert (second.runtime.folder / "model.xml").stat().st_mtime_ns == stamp  # reused


def test_an_export_another_process_installed_meanwhile_is_kept(
    tmp_path: Path, own_cache: Path
) -> None:
    """Two workers loading one checkpoint for the first time both build its export; the
    second to finish must not delete the first's, which that worker may be loading."""
    policy = Policy.load(_checkpoint(tmp_path / "ckpt"), runtime="openvino", cache_root=own_cache)
    key = ExportKey(policy.weights_sha256, config_digest(policy.config))
    in_use = policy.runtime.folder / "in-use-by-the-first-worker"
    in_use.write_text("")
    assert build_export(policy.model, key, own_cache) == policy.runtime.folder
    assert in_use.exists()  # kept, not replaced
    exports = [p.name for p in own_cache.iterdir() if not p.name.startswith(".")]  # no lock
    assert exports == [policy.runtime.folder.name]
    build_export(policy.model, key, own_cache, replace=True)  # as after a refused export
    assert not in_use.exists()
    check_manifest(policy.runtime.folder, key)


def test_compiled_models_are_cached_in_the_export_and_give_the_same_chunk(
    tmp_path: Path, own_cache: Path
) -> None:
    folder = _checkpoint(tmp_path / "ckpt")
    policy = Policy.load(folder, runtime="openvino", cache_root=own_cache)
    compiled = policy.runtime.folder / COMPILED_CACHE
    assert any(compiled.iterdir())  # the batch-1 model of the load's equivalence check
    batch = policy.batch(_observation())
    again = OpenVinoRuntime(policy.runtime.folder)  # a fresh Core: compiled from the blob
    again._stamp += 1  # not this process's compiled model (keyed by the graph's mtime)
    text = None if batch.text is None else batch.text.numpy()
    second = again.run(batch.state.numpy(), batch.images.numpy(), text)
    assert np.array_equal(policy.predict_normalised(batch).numpy(), second)


def test_an_export_of_other_weights_is_refused(tmp_path: Path, cache: Path) -> None:
    policy = Policy.load(_checkpoint(tmp_path / "a"), runtime="openvino", cache_root=cache)
    other = ExportKey("f" * 64, config_digest(policy.config))
    with pytest.raises(ExportMismatch, match="weights_sha256"):
        check_manifest(policy.runtime.folder, other)


def test_a_forged_manifest_is_caught_by_the_equivalence_check(
    tmp_path: Path, own_cache: Path, caplog: pytest.LogCaptureFixture
) -> None:
    cache = own_cache
    """An export whose manifest claims B's weights but holds A's graph is rebuilt for B."""
    a = Policy.load(_checkpoint(tmp_path / "a", seed=0), runtime="openvino", cache_root=cache)
    b_folder = _checkpoint(tmp_path / "b", seed=1)
    b = Policy.load(b_folder, runtime="torch")
    key = ExportKey(b.weights_sha256, config_digest(b.config))
    shutil.copytree(a.runtime.folder, key.folder(cache))
    manifest = key.folder(cache) / MANIFEST
    manifest.write_text(json.dumps({**json.loads(manifest.read_text()), **key.to_json()}))
    with caplog.at_level(logging.WARNING):
        fast = Policy.load(b_folder, runtime="openvino", cache_root=cache)
    assert "differs from the torch model" in caplog.text and "rebuilding" in caplog.text
    obs = _observation()
    np.testing.assert_allclose(fast.predict(obs).actions, b.predict(obs).actions, atol=1e-4)


def test_a_corrupt_export_is_named_and_rebuilt(
    tmp_path: Path, own_cache: Path, caplog: pytest.LogCaptureFixture
) -> None:
    cache = own_cache
    folder = _checkpoint(tmp_path / "ckpt")
    first = Policy.load(folder, runtime="openvino", cache_root=cache)
    graph = first.runtime.folder / "model.xml"
    graph.write_text("<not a model")
    with caplog.at_level(logging.WARNING):
        again = Policy.load(folder, runtime="openvino", cache_root=cache)
    assert str(graph) in caplog.text
    assert isinstance(again.runtime, OpenVinoRuntime)
    assert graph.read_text().startswith("<?xml")


def test_auto_falls_back_to_torch_with_a_warning(
    tmp_path: Path, own_cache: Path, caplog: pytest.LogCaptureFixture, monkeypatch
) -> None:
    cache = own_cache

    def no_openvino():
        raise ExportError("the openvino runtime needs the 'openvino' package")

    monkeypatch.setattr("services.policy.runtime.export.import_openvino", no_openvino)
    folder = _checkpoint(tmp_path / "ckpt")
    with caplog.at_level(logging.WARNING):
        policy = Policy.load(folder, cache_root=cache)
    assert isinstance(policy.runtime, TorchRuntime)
    assert "OpenVINO runtime unavailable" in caplog.text and "'openvino' package" in caplog.text
    with pytest.raises(ExportError, match="'openvino' package"):
        Policy.load(folder, runtime="openvino", cache_root=cache)


def test_runtime_choice(tmp_path: Path, cache: Path) -> None:
    folder = _checkpoint(tmp_path / "ckpt")
    default = "openvino-bf16" if _has_native_bf16() else "openvino"  # the CPU default
    assert Policy.load(folder, cache_root=cache).runtime.name == default
    assert Policy.load(folder, runtime="torch").runtime.name == "torch"
    with pytest.raises(PolicyConfigError, match="runtime 'tensorrt'"):
        Policy.load(folder, runtime="tensorrt")
    model = BiVLAModel(tiny_config())
    key = ExportKey("0" * 64, config_digest(model.config))
    cuda = torch.device("cuda")
    assert open_runtime("auto", model, key, cuda, cache_root=cache).name == "torch"  # GPU path
    with pytest.raises(PolicyConfigError, match="runs on the CPU"):
        open_runtime("openvino", model, key, cuda, cache_root=cache)


def test_the_cache_lies_outside_the_checkout(monkeypatch, tmp_path: Path) -> None:
    monkeypatch.delenv("BIVLA_POLICY_CACHE", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert default_cache_root() == tmp_path / "bivla" / "policy"
    monkeypatch.setenv("BIVLA_POLICY_CACHE", str(tmp_path / "mine"))
    assert default_cache_root() == tmp_path / "mine"


def test_an_unwritable_cache_falls_back_to_torch(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    folder = _checkpoint(tmp_path / "ckpt")
    blocked = tmp_path / "not-a-folder"
    blocked.write_text("a file where the cache would go")
    with caplog.at_level(logging.WARNING):
        policy = Policy.load(folder, cache_root=blocked)
    assert isinstance(policy.runtime, TorchRuntime)
    assert "cannot write the export cache" in caplog.text and str(blocked) in caplog.text


def _has_native_bf16() -> bool:
    openvino = import_openvino()
    return "BF16" in openvino.Core().get_property("CPU", "OPTIMIZATION_CAPABILITIES")


def test_importing_openvino_sends_no_telemetry() -> None:
    # ``import openvino`` queues a usage event for Google Analytics on a sender thread unless
    # opted out; a fresh process, so that no earlier import hides it
    probe = (
        "import os, threading\n"
        "os.environ.pop('OPENVINO_TELEMETRY_OPTOUT', None)\n"
        "from services.policy.runtime.export import import_openvino\n"
        "import_openvino()\n"
        "names = [t.name for t in threading.enumerate()]\n"
        "print(os.environ['OPENVINO_TELEMETRY_OPTOUT'], 'telemetry' in ' '.join(names))\n"
    )
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                         cwd=ROOT, timeout=120, check=True)  # fmt: skip
    assert out.stdout.split() == ["1", "False"], out.stderr


@pytest.mark.skipif(not _has_native_bf16(), reason="this CPU has no native bf16")
def test_bf16_runs_the_same_export_close_to_torch(tmp_path: Path, cache: Path) -> None:
    folder = _checkpoint(tmp_path / "ckpt")
    fast = Policy.load(folder, runtime="openvino-bf16", cache_root=cache)
    exact = Policy.load(folder, runtime="openvino", cache_root=cache)
    assert fast.runtime.name == "openvino-bf16" and exact.runtime.name == "openvino"
    assert fast.runtime.folder == exact.runtime.folder  # one export, two precisions
    batch = exact.batch(_observation())
    diff = np.abs(fast.predict_normalised(batch) - exact.predict_normalised(batch)).max()
    assert 0 < diff <= BF16_TOL  # rounded, so not identical, but the same model


def test_without_native_bf16_it_is_refused_and_auto_runs_float32(
    monkeypatch, tmp_path: Path, cache: Path
) -> None:
    openvino = import_openvino()
    real = openvino.Core.get_property

    def no_bf16(core, device, name):
        value = real(core, device, name)
        return [c for c in value if c != "BF16"] if name == "OPTIMIZATION_CAPABILITIES" else value

    monkeypatch.setattr(openvino.Core, "get_property", no_bf16)
    folder = _checkpoint(tmp_path / "ckpt")
    with pytest.raises(ExportError, match="no native bf16; use --runtime openvino"):
        Policy.load(folder, runtime="openvino-bf16", cache_root=cache)
    assert Policy.load(folder, cache_root=cache).runtime.name == "openvino"  # auto: float32

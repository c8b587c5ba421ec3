"""Inference runtimes: the same normalised forward pass on torch (the reference, and the GPU
path) or on OpenVINO (the CPU default).

``run(state (B, 15), images (B, N_cam, 3, H, W), text (B, D) | None) -> (B, k, 15)`` float32,
normalised, z = 0. Choosing one (:func:`open_runtime`; names in
:mod:`services.policy.runtime.names`):

* ``torch``: eager PyTorch on the checkpoint's device.
* ``openvino``: the cached export of these weights (built on first use, see
  :mod:`services.policy.runtime.export`), compiled for each batch size it meets (static shapes run
  faster than dynamic ones), float32 throughout. On opening, it must give the torch model's
  chunk within :data:`EQUIVALENCE_TOL` on a fixed random input, or it is refused.
* ``openvino-bf16``: the same export run in bfloat16 where the CPU computes it natively (AMX or
  AVX-512 BF16), about twice as fast; its chunks differ from torch's by ~1e-2 (normalised), so it
  is checked against :data:`BF16_TOL`, which still refuses other weights. Where the CPU has no
  native bf16 it is refused (OpenVINO would run float32 and the name would lie).
* ``auto`` (default): ``openvino-bf16`` on a CPU with native bf16, else ``openvino``; ``torch``
  on CUDA. If the export cannot be built, read or trusted, a warning names the file and the
  reason and torch is used. bf16 was chosen on 50 trials per condition of each task against
  float32, side by side (docs/experiments/2026-12-18-bf16-default.md).
"""

from __future__ import annotations

import logging
import os
import threading
from pathlib import Path
from typing import Any, Final, Protocol

import numpy as np
import torch

from services.policy.errors import PolicyConfigError
from services.policy.modeling.act import BiVLAModel
from services.policy.runtime.export import (
    GRAPH,
    ExportError,
    ExportKey,
    ExportMismatch,
    InferenceGraph,
    build_export,
    check_manifest,
    default_cache_root,
    example_inputs,
    import_openvino,
)
from services.policy.runtime.export_lock import export_lock
from services.policy.runtime.names import RUNTIMES

log = logging.getLogger(__name__)

EQUIVALENCE_TOL: Final = 1e-4
"""Largest |difference| of a normalised chunk value between a float32 export and torch."""
BF16_TOL: Final = 0.1
"""Largest |difference| for the bfloat16 run (measured ~0.02 on the shipped weights; other
weights differ by O(1))."""
COMPILED_CACHE: Final = "compiled"
"""Folder of an export that holds OpenVINO's compiled models (``CACHE_DIR``)."""
PRECISIONS: Final = {"openvino": "f32", "openvino-bf16": "bf16"}
"""OpenVINO runtime name -> its ``INFERENCE_PRECISION_HINT``."""


class Runtime(Protocol):
    name: str

    def run(self, state: np.ndarray, images: np.ndarray, text: np.ndarray | None) -> np.ndarray: ...


class TorchRuntime:
    """Eager PyTorch: ``model`` in eval mode on ``device``."""

    name = "torch"

    def __init__(self, model: BiVLAModel, device: torch.device) -> None:
        self.graph = InferenceGraph(model)
        self.device = device

    @torch.inference_mode()
    def run(self, state: np.ndarray, images: np.ndarray, text: np.ndarray | None) -> np.ndarray:
        tensors = [torch.from_numpy(a).to(self.device) for a in (state, images)]
        text_t = None if text is None else torch.from_numpy(text).to(self.device)
        return self.graph(*tensors, text_t).float().cpu().numpy()


_COMPILED: dict[tuple[str, int, int, int, str], Any] = {}
"""Compiled models of this process, by (graph file, its mtime, batch, threads, precision), never
freed.

OpenVINO's CPU plugin gives the compiling thread a larger signal stack (the AMX state) and puts
the previous one back when the compiled model is freed; freed out of order, a thread was left
with a freed stack and the next Ctrl-C crashed the process (two policies loaded, then both
dropped). A process compiles a handful of these, so they are kept until it exits."""
_COMPILED_LOCK = threading.Lock()


class OpenVinoRuntime:
    """An OpenVINO export on the CPU, one compiled model per batch size (``threads`` each), run
    in ``precision`` (``f32`` or ``bf16``; the name is ``openvino`` or ``openvino-bf16``).

    Raises:
        ExportError: the export cannot be read, or ``bf16`` on a CPU without native bf16.
    """

    def __init__(self, folder: Path, threads: int = 1, precision: str = "f32") -> None:
        self._ov = import_openvino()
        self.folder, self.threads, self.precision = folder, max(1, threads), precision
        self.name = "openvino" if precision == "f32" else f"openvino-{precision}"
        require_native(self._ov, precision)
        self._graph = folder / GRAPH
        try:
            self._model = self._ov.Core().read_model(str(self._graph))
            self._stamp = (folder / "model.bin").stat().st_mtime_ns
        except Exception as exc:  # OpenVINO raises many types; each means a corrupt export
            raise ExportError(f"cannot read export {self._graph}: {exc}") from exc
        self._requests: dict[int, Any] = {}

    def _request(self, batch: int) -> Any:
        key = (str(self._graph), self._stamp, batch, self.threads, self.precision)
        with _COMPILED_LOCK:
            compiled = _COMPILED.get(key)
        if compiled is None:
            # the export lock first, as open_openvino takes it (one lock order: no deadlock)
            with export_lock(self.folder), _COMPILED_LOCK:  # CACHE_DIR blobs: written in place
                compiled = _COMPILED.get(key)  # another thread may have compiled it meanwhile
                if compiled is None:
                    compiled = _COMPILED[key] = self._compile(batch)
        with _COMPILED_LOCK:
            if batch not in self._requests:  # one request per runtime: its own output buffer
                self._requests[batch] = compiled.create_infer_request()
            return self._requests[batch]

    def _compile(self, batch: int) -> Any:
        model = self._model.clone()
        model.reshape({p.get_any_name(): [batch, *list(p.get_partial_shape())[1:]]
                       for p in model.inputs})  # fmt: skip
        return self._ov.Core().compile_model(model, "CPU", self._settings())

    def _settings(self) -> dict[str, Any]:
        """The CPU plugin's settings: with OpenVINO's compiled-model cache in the export's
        :data:`COMPILED_CACHE` folder where it is writable (a compile then takes ~0.4 s of CPU
        instead of ~1.1 s; each batch size and precision is a blob of ~46 MB for the shipped
        model; rebuilding the export removes them with it)."""
        settings: dict[str, Any] = {
            "INFERENCE_NUM_THREADS": self.threads, "PERFORMANCE_HINT": "LATENCY",
            "INFERENCE_PRECISION_HINT": self.precision,
        }  # fmt: skip
        if os.access(self.folder, os.W_OK):
            settings["CACHE_DIR"] = str(self.folder / COMPILED_CACHE)
        return settings

    def run(self, state: np.ndarray, images: np.ndarray, text: np.ndarray | None) -> np.ndarray:
        """A batch of any size, run on the model compiled for :func:`compiled_batch` of it: the
        rows past the batch repeat its last one and are dropped (rows do not depend on each
        other), so a batch that shrinks as trials end compiles 4 models, not 8."""
        inputs = [state, images] if text is None else [state, images, text]
        rows = len(state)
        size = compiled_batch(rows)
        if size != rows:
            inputs = [np.concatenate([a, np.repeat(a[-1:], size - rows, axis=0)]) for a in inputs]
        request = self._request(size)
        request.infer([np.ascontiguousarray(a, dtype=np.float32) for a in inputs])
        return np.array(request.get_output_tensor(0).data[:rows], dtype=np.float32)


def compiled_batch(rows: int) -> int:
    """The batch size a batch of ``rows`` runs at: the next power of two (compiling a model
    takes ~0.85 s, a padded row of batch 8 ~6 ms)."""
    return 1 << max(0, rows - 1).bit_length()


def require_native(ov: Any, precision: str) -> None:
    """Refuse a ``precision`` that OpenVINO's CPU plugin does not compute natively here (it
    would silently run float32).

    Raises:
        ExportError: not native (``f32`` always is).
    """
    if not has_native(ov, precision):
        raise ExportError(f"this CPU has no native {precision}; use --runtime openvino")


def has_native(ov: Any, precision: str) -> bool:
    """Whether OpenVINO's CPU plugin computes ``precision`` natively here (``f32`` always)."""
    capabilities = ov.Core().get_property("CPU", "OPTIMIZATION_CAPABILITIES")
    return precision == "f32" or precision.upper() in {str(c).upper() for c in capabilities}


def check_equivalence(
    runtime: Runtime, reference: Runtime, model: BiVLAModel, tolerance: float = EQUIVALENCE_TOL
) -> float:
    """Max |difference| between two runtimes on a fixed random input (batch 1, the size a
    policy server compiles anyway).

    Raises:
        ExportMismatch: the difference exceeds ``tolerance``.
    """
    inputs = [t.numpy() for t in example_inputs(model.config, batch=1, seed=1)]
    text = inputs[2] if len(inputs) > 2 else None
    diff = float(np.abs(runtime.run(*inputs[:2], text) - reference.run(*inputs[:2], text)).max())
    if not diff <= tolerance:
        raise ExportMismatch(
            f"{runtime.name} export differs from the torch model by {diff:.3g} "
            f"(tolerance {tolerance:g}): refused"
        )
    return diff


def open_openvino(
    model: BiVLAModel,
    key: ExportKey,
    threads: int,
    cache_root: Path | None = None,
    precision: str = "f32",
) -> OpenVinoRuntime:
    """The checked OpenVINO runtime of ``model``: its export from the cache, built (or rebuilt,
    when the cached one is refused) as needed, run in ``precision``.

    Raises:
        ExportError: no export can be built, the rebuilt one is refused too, or ``bf16`` is not
            native here.
    """
    root = cache_root or default_cache_root()
    require_native(import_openvino(), precision)
    with export_lock(key.folder(root)):  # another worker may be building or compiling it now
        return _open_checked(model, key, root, threads, precision)


def _open_checked(
    model: BiVLAModel, key: ExportKey, root: Path, threads: int, precision: str
) -> OpenVinoRuntime:
    """:func:`open_openvino`'s work, under the export's lock."""
    folder = key.folder(root)
    tolerance = EQUIVALENCE_TOL if precision == "f32" else BF16_TOL
    reference = TorchRuntime(model, torch.device("cpu"))
    refused = False
    if folder.exists():
        try:
            check_manifest(folder, key)
            runtime = OpenVinoRuntime(folder, threads, precision)
            check_equivalence(runtime, reference, model, tolerance)
            return runtime
        except ExportError as exc:
            log.warning("%s; rebuilding the export", exc)
            refused = True
    log.info("exporting the policy for OpenVINO into %s (once per checkpoint)", folder)
    runtime = OpenVinoRuntime(build_export(model, key, root, replace=refused), threads, precision)
    check_equivalence(runtime, reference, model, tolerance)
    return runtime


def open_runtime(
    name: str,
    model: BiVLAModel,
    key: ExportKey,
    device: torch.device,
    threads: int = 1,
    cache_root: Path | None = None,
) -> Runtime:
    """The runtime ``name`` (see the module docstring) for ``model``.

    Raises:
        PolicyConfigError: an unknown name, or ``openvino`` on a CUDA device.
        ExportError: ``openvino`` asked for by name and unavailable (``auto`` falls back).
    """
    if name not in RUNTIMES:
        raise PolicyConfigError(f"runtime {name!r}: expected one of {', '.join(RUNTIMES)}")
    if name == "torch" or (name == "auto" and device.type != "cpu"):
        return TorchRuntime(model, device)
    if device.type != "cpu":
        raise PolicyConfigError(f"runtime {name!r} runs on the CPU, not on {device}")
    if name in PRECISIONS:
        return open_openvino(model, key, threads, cache_root, PRECISIONS[name])
    try:
        precision = "bf16" if has_native(import_openvino(), "bf16") else "f32"
        return open_openvino(model, key, threads, cache_root, precision)
    except ExportError as exc:
        log.warning("OpenVINO runtime unavailable (%s): using torch", exc)
        return TorchRuntime(model, device)

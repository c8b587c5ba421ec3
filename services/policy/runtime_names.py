"""The names of the inference runtimes, importable without torch or OpenVINO (the CLIs and the
settings list them before a model is loaded). What each one is: :mod:`services.policy.runtime`.
"""

from __future__ import annotations

from typing import Final, Literal

RuntimeName = Literal["auto", "openvino", "openvino-bf16", "torch"]
RUNTIMES: Final[tuple[RuntimeName, ...]] = ("auto", "openvino", "openvino-bf16", "torch")
RUNTIME_HELP: Final = (
    "inference runtime: auto (OpenVINO float32 on CPU, torch on CUDA), openvino (float32), "
    "openvino-bf16 (bfloat16 on CPUs with native bf16, ~2x faster, not bit-equivalent) or "
    "torch (the reference)"
)

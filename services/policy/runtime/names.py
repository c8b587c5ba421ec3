"""The names of the inference runtimes, importable without torch or OpenVINO (the CLIs and the
settings list them before a model is loaded). What each one is: :mod:`.backends`.
"""

from __future__ import annotations

from typing import Final, Literal

RuntimeName = Literal["auto", "openvino", "openvino-bf16", "torch"]
RUNTIMES: Final[tuple[RuntimeName, ...]] = ("auto", "openvino", "openvino-bf16", "torch")
RUNTIME_HELP: Final = (
    "inference runtime: auto (OpenVINO in bfloat16 where the CPU has it natively, else float32; "
    "torch on CUDA), openvino (float32), openvino-bf16 (bfloat16, ~2x faster, chunks within "
    "~0.02 of float32) or torch (the reference)"
)

# The optimizer step alone: per-tensor, foreach and fused AdamW (and gradient clipping) on
# the frozen-15 model's trainable parameters, random gradients, 1 thread; median ms of 5.
# Usage (repo root): .venv/bin/python results/2026-12-18-fused-adamw/optimizer-step.py
import statistics
import time

import torch

from services.policy.configuration import PolicyConfig
from services.policy.modeling.act import BiVLAModel

torch.set_num_threads(1)
m = BiVLAModel(PolicyConfig(frozen_blocks=15, pretrained=False))
params = [p for p in m.parameters() if p.requires_grad]
for p in params:
    p.grad = torch.randn_like(p)
opts = {
    k: torch.optim.AdamW(params, lr=1e-4, weight_decay=1e-4, **kw)
    for k, kw in {"default": {}, "foreach": {"foreach": True}, "fused": {"fused": True}}.items()
}
res = {k: [] for k in opts}
clip = {"clip_default": [], "clip_foreach": []}
for _ in range(6):
    for k, o in opts.items():
        t = time.perf_counter()
        o.step()
        res[k].append((time.perf_counter() - t) * 1000)
    t = time.perf_counter()
    torch.nn.utils.clip_grad_norm_(params, 10.0, foreach=False)
    clip["clip_default"].append((time.perf_counter() - t) * 1000)
    t = time.perf_counter()
    torch.nn.utils.clip_grad_norm_(params, 10.0, foreach=True)
    clip["clip_foreach"].append((time.perf_counter() - t) * 1000)
for k, v in {**res, **clip}.items():
    print(k, round(statistics.median(v[1:]), 1))

# A warm training step of the default recipe (frozen 15, bf16, synthetic samples), eager or
# with torch.compile of the transformer encoder, decoder and CVAE encoder; median ms of 10.
# Usage (repo root): .venv/bin/python results/2026-12-18-fused-adamw/compile-step.py eager|compile
import statistics
import sys
import time

import numpy as np
import torch

from services.policy.configuration import PolicyConfig
from services.policy.data.samples import collate
from services.policy.data.synthetic import SyntheticDabi
from services.policy.modeling.act import BiVLAModel
from services.policy.processing import compute_stats
from services.policy.training.config import TrainConfig
from services.policy.training.loop import _step, autocast_dtype, feature_cache, make_optimizer

torch.set_num_threads(1)
mode = sys.argv[1]
config = PolicyConfig(frozen_blocks=15, pretrained=False, text_dim=384)
data = SyntheticDabi(8, config.chunk_size, config.image_size)
samples = [data[i] for i in range(8)]
stats = compute_stats(samples)
emb = {t: np.ones(384, np.float32) for t in data.tasks}
torch.manual_seed(0)
model = BiVLAModel(config).train()
train = TrainConfig(precision="bf16")
opt, cache = make_optimizer(model, train), feature_cache(model, train)
if mode == "compile":
    model.encoder = torch.compile(model.encoder)
    model.decoder = torch.compile(model.decoder)
    model.vae = torch.compile(model.vae)
dtype = autocast_dtype("bf16", torch.device("cpu"))


def step():
    batch = collate(samples, config, stats, emb, torch.device("cpu"))
    batch.features = cache.features(samples, batch.images)
    return _step(model, opt, batch, 10.0, dtype)


t = time.perf_counter()
step()
step()
print("warm", time.perf_counter() - t, flush=True)
ts = []
for _ in range(10):
    t = time.perf_counter()
    step()
    ts.append(time.perf_counter() - t)
print(mode, "median step ms", 1000 * statistics.median(ts))

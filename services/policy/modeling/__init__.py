"""Modules of the Bi-VLA model: FiLM, the EfficientNet image encoder, positions, the CVAE."""

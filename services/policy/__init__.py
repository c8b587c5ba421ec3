"""The Bi-VLA / Bi-ACT policy: model, training and a Zenoh-independent inference API.

``Policy.load(dir).predict(observation) -> ActionChunk`` lives in :mod:`.inference`; training in
:mod:`.training` (``bivla train``). Heavy imports (torch) stay inside those modules.
"""

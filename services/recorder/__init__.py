"""The recorder service, the dataset tools and DABI.

* ``python -m services.recorder`` (:mod:`.recording.main`) subscribes to ``bivla/{robot}/**`` and,
  per episode (bounded by ``episode_started`` / ``episode_ended`` events, messages routed by their
  ``episode`` field), writes ``ROOT/raw/<episode>.mcap`` (every message as received, joints at
  1 kHz) and, at episode end on a background thread, appends the episode to the
  LeRobotDataset v3.0 at ``ROOT/dataset`` (:mod:`.dataset.writer`, layout in
  :mod:`.dataset.layout`), with the 1 kHz record beside it in ``joints_1khz/``.
* The recorder's dataset receives every episode whatever its outcome (outcome, condition and
  seed are columns of ``meta/episodes``); ``BIVLA_RECORDER_ONLY_SUCCESS=1`` keeps failures in
  the raw log only. ``bivla collect`` runs its own recorder with ``only_success`` into
  ``--out``, so a collected folder holds exactly the kept demonstrations
  (:mod:`.collection.collect`); :class:`services.policy.data.dabi.DabiDataset` can also filter by
  ``outcomes``.
* Crash safety: files are written under temporary names and renamed; ``meta/episodes`` is the
  commit point; on start the writer deletes uncommitted files and :mod:`.recording.recovery`
  rebuilds logged-but-unwritten episodes and discards (with a log line) those cut by a crash.
* ``bivla dataset info|validate|plot`` (:mod:`.dataset.cli`). DABI training samples are the
  policy's (:mod:`services.policy.data.dabi`): the recorder does not need torch.

Logic modules never import zenoh; only :mod:`.recording.main` does.
"""

"""An episode in Rerun: joints as time series, camera frames as images, events as text logs.

Entities, all on the ``sim_time`` timeline (simulation time, s):

* ``joints/{joint}/{quantity}/{arm}``: scalars, ``joint`` in ``joint1..joint4, gripper``,
  ``quantity`` in ``angle`` (rad; m), ``velocity`` (rad/s; m/s), ``torque`` (N*m; N), ``arm``
  ``leader`` or ``follower`` (so one plot holds both arms of a joint);
* ``camera/{camera}``: JPEG images (``overhead``, ``gripper``);
* ``events``: text logs (phases, start, end and outcome, mode changes, faults);
* ``episode``: the episode's facts as a static markdown document.

Needs the optional ``rerun-sdk`` (``pip install 'bivla[view]'``).
"""

from __future__ import annotations

from pathlib import Path

from bivla.joints import ARMS, STATE_NAMES
from services.interop.episode_source import EpisodeStreams
from services.interop.errors import InteropError
from services.interop.events import Severity

TIMELINE = "sim_time"
APPLICATION_ID = "bivla"


def _rerun():
    try:
        import rerun
    except ImportError:
        raise InteropError(
            "bivla view needs rerun-sdk: pip install 'bivla[view]' (or 'rerun-sdk>=0.46,<0.47')"
        ) from None
    return rerun


def joint_entity(state_name: str, arm: str) -> str:
    """``joint1.angle``, ``leader`` -> ``joints/joint1/angle/leader``."""
    joint, quantity = state_name.split(".")
    return f"joints/{joint}/{quantity}/{arm}"


def _facts_markdown(streams: EpisodeStreams) -> str:
    rows = "\n".join(f"| {k} | {v} |" for k, v in streams.facts.items())
    return f"# {streams.name}\n\n| | |\n|---|---|\n{rows}\n"


def log_episode(streams: EpisodeStreams, recording) -> None:
    """Send every stream of ``streams`` to ``recording`` (a ``rerun.RecordingStream``)."""
    rr = _rerun()
    times = rr.TimeColumn(TIMELINE, duration=streams.joints.time)
    for arm in ARMS:
        values = getattr(streams.joints, arm)
        for i, name in enumerate(STATE_NAMES):
            columns = rr.Scalars.columns(scalars=values[:, i])
            rr.send_columns(
                joint_entity(name, arm), indexes=[times], columns=columns, recording=recording
            )
    for camera, (frame_times, jpegs) in streams.images.items():
        columns = rr.EncodedImage.columns(blob=jpegs, media_type=["image/jpeg"] * len(jpegs))
        index = rr.TimeColumn(TIMELINE, duration=frame_times)
        rr.send_columns(f"camera/{camera}", indexes=[index], columns=columns, recording=recording)
    levels = {Severity.INFO: "INFO", Severity.WARNING: "WARN", Severity.ERROR: "ERROR"}
    for line in streams.events:
        recording.set_time(TIMELINE, duration=line.time)
        recording.log("events", rr.TextLog(line.text, level=levels[line.severity]))
    recording.log("episode", rr.TextDocument(_facts_markdown(streams), media_type="text/markdown"),
                  static=True)  # fmt: skip


def view(streams: EpisodeStreams, save: Path | None = None) -> Path | None:
    """Write ``streams`` to the ``.rrd`` file ``save``, or show them in a spawned Rerun viewer
    (``save`` None; needs a display). Returns the file written, if any."""
    rr = _rerun()
    recording = rr.RecordingStream(APPLICATION_ID, recording_id=streams.name)
    if save is not None:
        save.parent.mkdir(parents=True, exist_ok=True)
        recording.save(save)
    else:
        recording.spawn()
    try:
        log_episode(streams, recording)
    finally:
        recording.flush()
        recording.disconnect()
    return save

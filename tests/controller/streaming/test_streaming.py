"""The streamer's logic: records -> joint samples, snapshots -> frames (fake renderer, lists)."""

from __future__ import annotations

import threading
from typing import ClassVar

import numpy as np
import pytest

from bivla.codec import decode, encode
from bivla.messages import Frame, FrameEncoding, JointSample, RobotMode
from services.controller.sim.frames import FrameSettings
from services.controller.streaming.loop_side import EpisodeSlots, SharedFrameSource, StreamedOutputs
from services.controller.streaming.shared_state import Layout, SharedState, _Header
from services.controller.streaming.streamer import Streamer, run_pumps

SETTINGS = FrameSettings(32, 24, FrameEncoding.RAW)


class FakeRenderer:
    """Paints each camera with the first qpos value (so a frame says which state it shows)."""

    made: ClassVar[list[str]] = []

    def __init__(self, task: str) -> None:
        FakeRenderer.made.append(task)

    def render(self, qpos: np.ndarray) -> dict[str, np.ndarray]:
        image = np.full((24, 32, 3), int(qpos[0]) % 256, np.uint8)
        return {"overhead": image, "gripper": image}

    def close(self) -> None:
        pass


class FakeData:
    def __init__(self) -> None:
        self.qpos = np.zeros(9)
        self.time = 0.0


class FakeWorkcell:
    def __init__(self) -> None:
        self.data = FakeData()


@pytest.fixture
def setup():
    layout = Layout(64, 32 * 24 * 3 + 64, 2)
    state = SharedState(bytearray(layout.size), layout, create=True)
    slots = EpisodeSlots(state)
    samples: list[JointSample] = []
    frames: list[Frame] = []
    FakeRenderer.made = []
    streamer = Streamer(state, SETTINGS, samples.append, frames.append, FakeRenderer)
    return state, slots, streamer, samples, frames


def sample(seq: int, episode: str | None) -> JointSample:
    rng = np.random.default_rng(seq)
    return JointSample(time=seq * 1e-3, seq=seq, mode=RobotMode.TELEOP,
                       leader=rng.normal(size=(3, 5)), follower=rng.normal(size=(3, 5)),
                       episode=episode, wall_time=1e9 + seq)  # fmt: skip


def test_every_sample_comes_out_equal_and_in_order(setup) -> None:
    state, slots, streamer, samples, _ = setup
    out = StreamedOutputs(state, slots, event=lambda e: None)
    sent = [sample(i, None if i < 3 else "ep-1") for i in range(10)]
    for s in sent:
        out.joints(s)
    assert streamer.step()
    assert samples == sent
    assert not streamer.step()  # nothing new


def test_a_snapshot_is_rendered_published_and_read_back(setup) -> None:
    state, slots, streamer, _, frames = setup
    workcell = FakeWorkcell()
    source = SharedFrameSource(state, slots, workcell, SETTINGS)
    state.set_task("two-target")
    assert source.latest() == {}
    workcell.data.qpos[0], workcell.data.time = 7.0, 0.01
    source.capture("ep-2")
    streamer.step()
    assert FakeRenderer.made == ["two-target"]
    assert sorted(f.camera for f in frames) == ["gripper", "overhead"]
    assert all(f.episode == "ep-2" and f.time == 0.01 for f in frames)
    latest = source.latest()
    assert set(latest) == {"overhead", "gripper"}
    image = np.frombuffer(latest["overhead"].data, np.uint8)
    assert (image == 7).all()
    # the published frame survives the codec
    assert decode(encode(frames[0])) == frames[0]


def test_a_new_scene_rebuilds_the_renderer_and_hides_old_frames(setup) -> None:
    state, slots, streamer, _, _ = setup
    workcell = FakeWorkcell()
    first = SharedFrameSource(state, slots, workcell, SETTINGS)
    state.set_task("two-target")
    first.capture(None)
    streamer.step()
    state.set_task("three-ball")
    second = SharedFrameSource(state, slots, workcell, SETTINGS)
    assert second.latest() == {}  # the first scene's frames are still in the slots
    second.capture(None)
    streamer.step()
    assert FakeRenderer.made == ["two-target", "three-ball"]
    assert {f.seq for f in second.latest().values()} == {1}


def test_the_streamers_render_equals_the_loops_own_render() -> None:
    """The streamer recompiles the task's model and draws from qpos alone: the images must be
    those the robot would have drawn itself at that state (gripper camera moves with the arm)."""
    from services.controller.streaming.streamer import MujocoSceneRenderer
    from services.simulator.cameras import Cameras
    from services.simulator.tasks import make_task

    cell = make_task("two-source").build_workcell()
    make_task("two-source").reset(cell, "down", 3)
    cell.follower.set_state(cell.follower.angles() + 0.2)
    cell.step(50)
    cell.forward()  # after mj_step the kinematics lag qpos by one step; the streamer's do not
    renderer = MujocoSceneRenderer("two-source", 126, 224)
    try:
        with Cameras(cell, size=(126, 224)) as own:
            theirs = renderer.render(cell.data.qpos.copy())
            for name in ("overhead", "gripper"):
                assert np.array_equal(theirs[name], own.render(name)), name
    finally:
        renderer.close()


def test_after_a_reset_the_previous_scenes_frames_are_not_shown(setup) -> None:
    """A reset that keeps the workcell must not let the policy see the old scene."""
    state, slots, streamer, _, _ = setup
    source = SharedFrameSource(state, slots, FakeWorkcell(), SETTINGS)
    state.set_task("two-target")
    source.capture(None)
    streamer.step()
    assert len(source.latest()) == 2
    source.forget()
    assert source.latest() == {}
    source.capture(None)
    streamer.step()
    assert {f.seq for f in source.latest().values()} == {1}


def test_the_in_process_source_forgets_too() -> None:
    from services.controller.sim.frames import FrameSource
    from services.simulator.tasks import make_task

    published: list[Frame] = []
    source = FrameSource(
        make_task("two-target").build_workcell(), SETTINGS, published.append, False
    )
    try:
        source.capture(None)
        assert len(source.latest()) == 2
        source.forget()
        assert source.latest() == {}
        source.capture(None)
        assert {f.seq for f in source.latest().values()} == {1}
    finally:
        source.close()


def test_a_slot_held_by_a_preempted_writer_is_read_later_not_fatal(setup) -> None:
    """On a busy machine a writer can be preempted mid-write for milliseconds; the reader
    must wait for the next look, not raise (that once killed a realtime robot's streamer)."""
    state, slots, streamer, _, _ = setup
    source = SharedFrameSource(state, slots, FakeWorkcell(), SETTINGS)
    state.set_task("two-target")
    source.capture(None)
    state.header[_Header.SNAP_LOCK] += 1  # the loop is "inside" write_snapshot
    assert state.read_snapshot(-1) is None
    assert not streamer.step()  # nothing rendered, nothing raised
    state.header[_Header.SNAP_LOCK] += 1
    assert streamer.step()
    before = source.latest()["overhead"]
    slot = state.frame_slot(0)
    slot.words[0] += 1  # the streamer is "inside" a newer frame's write
    slot.words[1] = before.seq + 1
    assert slot.read() is None
    assert source.latest()["overhead"] == before  # the frame before it, for this tick


def test_pumps_stop_together_when_either_fails() -> None:
    def failing_after(n: int):
        calls = []

        def work() -> bool:
            calls.append(1)
            if len(calls) > n:
                raise RuntimeError(f"failed after {n}")
            return False

        return work

    never_done = lambda: False  # noqa: E731
    with pytest.raises(RuntimeError, match="failed after 3"):
        run_pumps(failing_after(3), lambda: False, never_done)  # render fails
    with pytest.raises(RuntimeError, match="failed after 2"):
        run_pumps(lambda: False, failing_after(2), never_done)  # joint publishing fails
    assert not any(t.name == "joint-pump" for t in threading.enumerate())
    ticks = []
    run_pumps(lambda: ticks.append(1) or True, lambda: True, lambda: len(ticks) >= 5)
    assert len(ticks) == 5

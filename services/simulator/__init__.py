"""Simulated OpenManipulator-X workcell (MuJoCo): arms, ball, cameras, tasks and their judge.

Importing this package changes no setting; a process that renders calls :func:`.gl.configure`
before it first imports ``mujoco`` (the commands and service mains do). Public API (stable;
units: rad, rad/s, N*m; gripper m, m/s, N; arm arrays are (5,) in
:data:`bivla.joints.JOINT_NAMES` order):

* :mod:`.workcell` -- ``Workcell.for_layout(layout)`` (or a task's ``build_workcell()``): ``model``,
  ``data``, ``step(n=1)`` (1 ms each), ``time``, ``forward()``, ``reset()``, ``ball(name) ->
  BallPose(pos, quat, vel)``, ``set_ball(name, pos)``, ``ball_names()``, ``touching(geom) ->
  set[str]``, ``sim_state(ball) -> judge.SimState``, ``check()`` (raises ``SceneError`` on NaN or
  MuJoCo warnings). ``workcell.follower`` / ``workcell.leader`` are ``Arm``\\ s: ``angles()``,
  ``velocities()``, ``set_current(A)``, ``set_torque(N*m)`` (through the motor model, saturated),
  ``commanded_current()``, ``motor_torque()``, ``set_external_torque(tau)`` (``qfrc_applied``,
  e.g. an operator's hand on the leader), ``gravity_torque()`` (MuJoCo ``qfrc_bias``),
  ``set_state(angles, velocities)``, ``tcp_position()``, ``base_position()``.
* :mod:`.motor` -- ``MotorModel.omx()``: ``torque(current)``, ``current(torque)``,
  ``max_torque``, ``max_current``, ``kt`` (XM430-W350 joints, XL430-W250 finger slide).
* :mod:`.cameras` -- ``Cameras(workcell, size=(360, 640))``: ``render("overhead"|"gripper")``
  -> (H, W, 3) uint8 RGB, ``render_all()``; a context manager.
* :mod:`.tasks` -- ``TASKS`` (``two-target``, ``two-source``, ``three-ball``), ``make_task(name)``
  -> ``Task`` with ``conditions`` (``up``, ``down``), ``instruction(condition)``,
  ``source(condition)`` / ``target(condition)`` spots, ``time_limit`` (s), ``layout``,
  ``reset(workcell, condition, seed) -> Episode`` (source_xy, target_xy, start_angles, ...).
* :mod:`.judge` -- ``Phase`` (pick, move, place), ``Outcome`` (success, dropped, timeout),
  ``Judge(target_xy, start_xy, time_limit).update(SimState) -> list[Event(time, kind)]``.
* :mod:`.kinematics` -- analytic ``forward(q) -> (tcp_xyz, pitch)``, ``inverse(xyz, pitch) -> q``.
* :mod:`.planner` -- ``plan_pick_place(start, ball_xy, target_xy, variation) -> JointTrajectory``
  with ``sample(t) -> (angles (5,), velocities (5,))``, ``duration``, ``label(t)``;
  ``Variation.human(seed)`` for human-like per-demonstration differences.
* :mod:`.scripted` -- ``run_trial(task, condition, seed) -> TrialResult`` (follower tracks the
  plan with PD + gravity compensation; not the bilateral controller), ``pd_gravity_torque``.
* :mod:`.check` -- ``run_check()`` (compile/step/render/speed report, ``bivla sim check``).

Names in the MuJoCo model: ``follower/joint1`` ... ``follower/gripper`` (+ ``gripper_mimic``),
the same under ``leader/``; actuators named as their joints; sites ``follower/tcp``; cameras
``overhead`` and ``follower/gripper``; balls ``ball`` (+ ``distractor1``, ``distractor2``);
finger pads ``follower/pad_left``/``pad_right``; spots ``spot/<name>``.
"""

"""The robot service: the Robot (loop thread), its commands, episodes, chunk executor, frames, the
Zenoh side and the entry point (``python -m services.controller``, ``bivla robot``); the gym
environment runs the same scene in-process."""

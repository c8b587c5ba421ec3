"""Evaluation of policies in simulation (``bivla eval``) and the paper's whole experiment
(``bivla reproduce``). Trials run in-process with the real robot in lockstep, no Zenoh."""

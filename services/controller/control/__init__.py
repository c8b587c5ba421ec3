"""The pure bilateral control law: gains, filters, observers, models, the 4-channel law, limits,
modes, the controller, the arm-pair protocol and the loop that drives it. numpy only: no bus, no
simulator (the simulated pair is :mod:`services.controller.sim.workcell_pair`)."""

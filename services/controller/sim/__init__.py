"""The simulated workcell as the controller sees it: the arm pair, the scripted operator's hand on
the leader, a scene ready for an episode and its camera frames."""

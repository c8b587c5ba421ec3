"""``bivla collect``: scripted-operator demonstrations through a robot, the successful ones kept
in a dataset of their own."""

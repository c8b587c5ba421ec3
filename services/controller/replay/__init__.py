"""The replay policy server (``bivla replay-policy``) and the scripted demonstration it replays."""

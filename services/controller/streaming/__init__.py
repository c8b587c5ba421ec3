"""The streamer process of a realtime robot and the shared memory it shares with the loop: joint
records and snapshots out of the loop, frames back."""

"""Our episodes and datasets in the field's own tools: Foxglove (MCAP) and Rerun.

* ``bivla export mcap RAW.mcap`` (:mod:`.foxglove_mcap`): a raw episode log as an MCAP whose
  channels all carry Foxglove protobuf schemas.
* ``bivla view EPISODE|DATASET`` (:mod:`.rerun_view`): an episode in the Rerun viewer or a
  ``.rrd`` file.

Nothing here imports zenoh: these read the files the recorder wrote.
"""

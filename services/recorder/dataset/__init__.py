"""The LeRobotDataset v3.0 folder this project writes: layout, video, statistics, card, the
atomic writer, the reader, the validator, the plot and ``bivla dataset``."""

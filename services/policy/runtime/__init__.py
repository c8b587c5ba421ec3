"""The forward pass at inference: the runtime names (no torch), the torch and OpenVINO runtimes
and the OpenVINO export of a checkpoint."""

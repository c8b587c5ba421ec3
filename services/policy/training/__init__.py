"""Training (``bivla train``): the optimisation settings, the loop, augmentation, the weight
average, the frozen blocks' feature cache, Ctrl-C handling, the step profile and the loss plot."""

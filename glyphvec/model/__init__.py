"""The model and its training: the network, templates, losses, augmentation, the dataset,
the training loop and what it shares (checkpoints, run log, signals), the letter
classifier.  Imports inputs, geometry and the base; never output or apps."""

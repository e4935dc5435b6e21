"""The networks, for inference: configurations, PointNet++ and GAE (torch, and a numpy forward
pass), tensor ops, graph priors, the sphere prediction and the model file. The training losses
live with the training script (``tools/losses.py``), outside the extension."""

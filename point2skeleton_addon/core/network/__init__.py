"""The networks and their training: configurations, PointNet++ and GAE, tensor ops, graph priors,
losses, and the model file."""

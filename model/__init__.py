"""Learning: depth autoencoder, CFM velocity field, training, ODE inference, checkpoints."""

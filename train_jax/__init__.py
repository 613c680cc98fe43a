"""Pure-JAX training of the thesis CNN (no flax, no optax). Filled in by the training milestone."""

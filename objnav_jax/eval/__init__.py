"""objnav_jax.eval."""

"""objnav_jax.agent."""

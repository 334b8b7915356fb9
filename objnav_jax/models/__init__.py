"""objnav_jax.models."""

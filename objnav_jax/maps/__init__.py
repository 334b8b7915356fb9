"""objnav_jax.maps."""

"""objnav-jax: a JAX-batched evaluator for zero-shot object-goal navigation.

Subpackages: ``maps`` (pure JAX map ops, reusable), ``sim`` (environments and episodes),
``agent`` (the loop and frontier selectors), ``models`` (captioners, embedders, VLMs),
``eval`` (metrics, runner, reports).
"""

__version__ = "0.1.0"

"""Ray layer: environment worker actors, the model actor and the evaluation driver (the only package that imports ray)."""

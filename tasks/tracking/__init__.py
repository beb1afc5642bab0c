"""Motion tracking (DeepMimic / BeyondMimic): follow a reference clip of whole-body poses.

`mdp` holds the reward, termination and observation terms as pure functions over batched torch
tensors; `sampling` the adaptive start-phase sampler (reference-state initialisation that favours
the parts of the clip where episodes fail).
"""

"""Motion tracking (DeepMimic / BeyondMimic): follow a reference clip of whole-body poses.

`rewards` and `terminations` register the family's terms (config lines), `mdp` holds their math
(and the critic's observation terms) as pure functions over batched torch tensors; `sampling` the
adaptive start-phase sampler (reference-state initialisation that favours the parts of the clip
where episodes fail).
"""

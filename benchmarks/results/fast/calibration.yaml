# Fitted by `python -m sb3_core.evidence calibrate` (coverage target 0.95, holdout coverage 0.9915730337078652, 359 fit / 356 holdout decisions).
# Merge into an entry of hyperparams/core.yml (keep its other gate_kwargs keys):
gate_kwargs: {c_u: 0.0, c_0: 78.3957532030588}

# Fitted by `python -m sb3_core.evidence calibrate` (coverage target 0.95, holdout coverage 0.879746835443038, 174 fit / 158 holdout decisions).
# Merge into an entry of hyperparams/core.yml (keep its other gate_kwargs keys):
gate_kwargs: {c_u: 0.0, c_0: 668.9793155295599}

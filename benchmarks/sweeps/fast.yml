# The fast tier: every method and ablation, 10 seeds, 50k environment steps (gate steps included) on the
# velocity-free pendulum under the moderate shift; final evaluation on 20 held-out matched seeds under the five
# presets (nominal .. co-shift), the moderate one being the headline.
#   python -m sb3_core.evidence sweep benchmarks/sweeps/fast.yml --out benchmarks/results/fast --workers 2
#   python -m sb3_core.evidence report benchmarks/results/fast
suite: fast
name: fast
seeds: 10
budget: 50000

"""Forward and backward time of torch's fused LSTM and GRU on CORE's training minibatches, side by side.

The update runs each minibatch of whole sequences through one ``nn.LSTM`` / ``nn.GRU`` call (see
``sb3_core/common/recurrent.py``). Which of the two is cheaper depends on the torch build: on CPU, builds with
oneDNN run the LSTM through its fused kernel. This times both on the same input, interleaved, at the default
sizes (hidden 64, one layer) and the paper's (2 x 128), one torch thread, and prints the GRU / LSTM ratio.

    python benchmarks/rnn_kernels.py [--sequences 8] [--steps 32] [--input 39] [--repeats 30]
        [--out benchmarks/results/rnn_kernels.txt]
"""

from __future__ import annotations

import argparse
import pathlib
import sys
import time

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from core_speed import emit_report, load_average_line  # noqa: E402

SIZES = ((64, 1), (128, 2))


def seconds_per_pass(
    rnn_type: str, n_sequences: int, steps: int, input_dim: int, hidden: int, layers: int, repeats: int
) -> float:
    """Mean wall time of one forward and backward pass over a (n_sequences, steps, input_dim) batch."""
    import torch as th

    rnn_class = th.nn.LSTM if rnn_type == "lstm" else th.nn.GRU
    rnn = rnn_class(input_dim, hidden, num_layers=layers, batch_first=True)
    x = th.randn(n_sequences, steps, input_dim)
    h0 = th.zeros(layers, n_sequences, hidden)
    state = (h0, h0.clone()) if rnn_type == "lstm" else h0
    for _ in range(5):  # warm-up: first calls allocate and pick kernels
        rnn(x, state)[0].sum().backward()
    start = time.perf_counter()
    for _ in range(repeats):
        rnn(x, state)[0].sum().backward()
    return (time.perf_counter() - start) / repeats


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sequences", type=int, default=8, help="sequences per minibatch (256 steps / 32)")
    parser.add_argument("--steps", type=int, default=32, help="steps per sequence (chunk_len)")
    parser.add_argument("--input", type=int, default=39, help="features per step (MetaWorld's observation)")
    parser.add_argument("--repeats", type=int, default=30)
    parser.add_argument("--out", default=None, help="also write the report here")
    args = parser.parse_args()
    import torch as th

    th.set_num_threads(1)
    lines = [
        f"rnn_kernels: forward + backward of one minibatch ({args.sequences} sequences x {args.steps} steps x "
        f"{args.input} features), one torch thread, mean of {args.repeats}, best of 2 interleaved rounds",
        f"torch {th.__version__}, oneDNN available: {th.backends.mkldnn.is_available()}",
    ]
    for hidden, layers in SIZES:
        times: dict[str, list[float]] = {"lstm": [], "gru": []}
        for _ in range(2):
            for rnn_type in times:
                times[rnn_type].append(
                    seconds_per_pass(rnn_type, args.sequences, args.steps, args.input, hidden, layers, args.repeats)
                )
        lstm, gru = min(times["lstm"]), min(times["gru"])
        lines.append(
            f"hidden {hidden} x {layers}: LSTM {lstm * 1e3:.2f} ms, GRU {gru * 1e3:.2f} ms, GRU / LSTM {gru / lstm:.1f}"
        )
    lines.append(load_average_line())
    emit_report(lines, args.out)


if __name__ == "__main__":
    main()

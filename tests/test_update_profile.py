"""benchmarks/update_profile.py sorts profiler operators into the kinds its table reports."""

import pytest
from benchmark_scripts import load_benchmark


@pytest.fixture(scope="module")
def update_profile():
    return load_benchmark("update_profile")


@pytest.mark.parametrize(
    ("name", "kind"),
    [
        ("aten::mkldnn_rnn_layer", "recurrent kernels"),
        ("aten::mkldnn_rnn_layer_backward", "recurrent kernels"),
        ("aten::lstm_cell", "recurrent kernels"),
        ("autograd::engine::evaluate_function: MkldnnRnnLayerBackward0", "recurrent kernels"),
        ("aten::addmm", "matrix products"),
        ("aten::baddbmm", "matrix products"),
        ("aten::mm", "matrix products"),
        ("MmBackward0", "matrix products"),
        ("aten::tanh_backward", "activations"),
        ("aten::threshold_backward", "activations"),
        ("Optimizer.step#Adam.step", "optimiser"),
        ("aten::_fused_adam_", "optimiser"),
        ("aten::copy_", "other"),
        ("aten::linalg_vector_norm", "other"),
    ],
)
def test_operator_kinds(update_profile, name, kind):
    assert update_profile.kind_of(name) == kind

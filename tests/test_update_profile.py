"""benchmarks/update_profile.py sorts profiler operators into the kinds its table reports."""

import importlib.util
import pathlib

import pytest

REPO = pathlib.Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def update_profile():
    # benchmarks/ is a folder of scripts, not a package: load the script from its file
    spec = importlib.util.spec_from_file_location("update_profile", REPO / "benchmarks" / "update_profile.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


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

"""ONNX sessions are made once per model file and shared: the same file gives the same session, a file
rewritten since (size or modification time) a new one, a missing or malformed file a clear error."""

from __future__ import annotations

import os

import numpy as np
import pytest

from strata.backends.onnx.session import ModelError, load_session


def _save(path, factor: float) -> None:
    import onnx
    from onnx import TensorProto, helper, numpy_helper

    x = helper.make_tensor_value_info("x", TensorProto.FLOAT, [2])
    y = helper.make_tensor_value_info("y", TensorProto.FLOAT, [2])
    k = numpy_helper.from_array(np.full(2, factor, np.float32), "k")
    graph = helper.make_graph([helper.make_node("Mul", ["x", "k"], ["y"])], "scale", [x], [y], [k])
    onnx.save(helper.make_model(graph, opset_imports=[helper.make_opsetid("", 13)]), str(path))


def test_one_session_per_model_file(tmp_path):
    path = tmp_path / "scale.onnx"
    _save(path, 2.0)
    first = load_session(path, "test.model")
    assert load_session(str(path), "test.model") is first
    assert first.run(None, {"x": np.ones(2, np.float32)})[0].tolist() == [2.0, 2.0]
    _save(path, 3.0)
    os.utime(path, ns=(os.stat(path).st_atime_ns, os.stat(path).st_mtime_ns + 10**9))  # a later modification time
    second = load_session(path, "test.model")
    assert second is not first and second.run(None, {"x": np.ones(2, np.float32)})[0].tolist() == [3.0, 3.0]
    with pytest.raises(ModelError, match="test.model: model file not found"):
        load_session(tmp_path / "missing.onnx", "test.model")
    (tmp_path / "bad.onnx").write_bytes(b"not a graph")
    with pytest.raises(ModelError, match="'bad.onnx' is not a usable ONNX model"):
        load_session(tmp_path / "bad.onnx", "test.model")

import json

import pytest

from molding import paper
from molding.run_notebooks import strip_volatile


def test_strip_volatile_removes_run_dependent_metadata(tmp_path):
    nb = {
        "cells": [
            {
                "cell_type": "code",
                "metadata": {
                    "execution": {"iopub.execute_input": "2026-01-01T00:00:00Z"},
                    "papermill": {"duration": 1.0, "start_time": "x", "status": "completed"},
                    "tags": ["parameters"],
                },
                "source": "x = 1",
            }
        ],
        "metadata": {"papermill": {"duration": 3.0, "start_time": "x", "parameters": {"a": 1}}},
    }
    path = tmp_path / "n.ipynb"
    path.write_text(json.dumps(nb))
    strip_volatile(path)
    out = json.loads(path.read_text())
    assert out["cells"][0]["metadata"] == {"tags": ["parameters"]}
    assert out["metadata"]["papermill"] == {"parameters": {"a": 1}}
    first = path.read_bytes()
    strip_volatile(path)
    assert path.read_bytes() == first


def test_paper_loader_names_missing_and_bad_columns(tmp_path, monkeypatch):
    (tmp_path / "table4_prediction_errors.csv").write_text(
        "model_order,equation,forgetting,vn,fpe_MPa2\n1,12,0.75,0.147,0.153\n"
    )
    monkeypatch.setattr(paper, "PAPER", tmp_path)
    with pytest.raises(ValueError, match="vn_MPa2"):
        paper.table4()
    (tmp_path / "table4_prediction_errors.csv").write_text(
        "model_order,equation,forgetting,vn_MPa2,fpe_MPa2\n1,12,abc,0.147,0.153\n"
    )
    with pytest.raises(ValueError, match="forgetting"):
        paper.table4()

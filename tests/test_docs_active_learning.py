"""The Python examples of docs/active_learning.md run as written."""

from __future__ import annotations

import re
from pathlib import Path

from adacorl.amm.spec_files import read_spec_file

DOC = (Path(__file__).resolve().parents[1] / "docs" / "active_learning.md").read_text()


def test_the_examples_run(tmp_path):
    blocks = re.findall(r"```python\n(.*?)```", DOC, re.S)
    assert len(blocks) == 2
    ns = {"spec_file": tmp_path / "specs.yaml"}
    for code in blocks:
        exec(compile(code, "docs/active_learning.md", "exec"), ns)  # noqa: S102
    assert ns["sug"].picked.size == 3 and ns["data"].n_labels > 40
    assert len(read_spec_file(tmp_path / "specs.yaml")) == 1

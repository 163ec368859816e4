"""The README's first Python example runs as written (the Ray one needs a cluster's worth
of time and runs in test_ray.py's shorter form)."""

import re
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[2] / "README.md"


def python_blocks():
    if not README.exists():
        pytest.skip("needs the source tree")
    text = README.read_text(encoding="utf-8")
    section = text[text.index("## Python"):]
    section = section[: section.index("\n## ", 1)]
    return re.findall(r"```python\n(.*?)```", section, flags=re.S)


def test_the_first_python_example_runs_as_written(capsys):
    block = python_blocks()[0]
    namespace = {}
    exec(compile(block, str(README), "exec"), namespace)
    es, es2 = namespace["es"], namespace["es2"]
    assert es.iteration == 50
    import numpy as np

    np.testing.assert_array_equal(es2.ask(), es.ask())
    assert capsys.readouterr().out.strip()

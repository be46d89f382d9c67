"""The README's Python API example runs exactly as written, and the API behaves as it says."""

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import granslip

README = Path(__file__).resolve().parents[1] / "README.md"


def readme_example() -> str:
    text = README.read_text()
    m = re.search(r"<!-- api-example -->\n```python\n(.*?)```\n<!-- /api-example -->", text,
                  re.S)
    assert m, "the README lost its Python API example"
    return m.group(1)


@pytest.mark.slow
def test_the_readme_example_runs_as_written(tmp_path):
    (tmp_path / "example.py").write_text(readme_example())
    res = subprocess.run([sys.executable, "example.py"], cwd=tmp_path, capture_output=True,
                         text=True, timeout=600)
    assert res.returncode == 0, res.stderr[-3000:]
    assert "x = " in res.stdout and "psi = " in res.stdout
    run_dir = tmp_path / "runs" / "api-example"
    assert (run_dir / "my_figure.png").stat().st_size > 10_000
    assert (run_dir / "report" / "report.html").exists()
    steps = granslip.read_steps(run_dir)
    assert set(steps.seed) == {1, 2} and len(steps) > 50
    assert (steps.direction == "decompress").any()


def test_analysis_results_are_read_only(tiny_ensemble):
    a = granslip.Analysis([tiny_ensemble], bootstrap=20).compute()
    with pytest.raises(ValueError):
        a.ns[0] = 1.0
    with pytest.raises(ValueError):
        a.pressure[:] = 0.0
    res = a.results
    res["fit"]["x"] = -1.0  # a copy: the analysis keeps its own
    assert a.results["fit"]["x"] == a.x > 0
    assert a.x_interval[0] < a.x < a.x_interval[1]
    assert np.isfinite(a.psi) and a.ns_per_leg.shape == (3, len(a.pressure))


def test_config_changes_are_validated_copies():
    base = granslip.Config.preset("quick")
    cfg = base.with_changes({"system.n": 300, "contact.xmu": 0.5})
    assert (cfg.system.n, cfg.contact.xmu) == (300, 0.5)
    assert (base.system.n, base.contact.xmu) == (500, 0.1)
    with pytest.raises(ValueError, match="no such config key"):
        base.with_changes({"system.nn": 3})
    with pytest.raises(ValueError, match="contact.kn"):
        base.with_changes({"contact.kn": -1.0})
    copy = base.model_copy(deep=True)
    with pytest.raises(ValueError):
        copy.system.n = 3  # ordinary pydantic assignment is validated too

import json
import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

import empowered as em

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def rust_reference():
    """The reference run of `crates/empowered/examples/python_reference.rs`."""
    return run_rust_example("python_reference")


@pytest.fixture(scope="session")
def skills_reference():
    """The reference run of `crates/empowered/examples/skills_reference.rs`."""
    return run_rust_example("skills_reference")


def run_rust_example(name):
    """The JSON that the Rust example `name` prints.

    Built with the feature set of `cargo test --workspace` (the whole workspace's examples),
    so after the Rust tests this compiles nothing; `-p empowered` alone would resolve other
    features and rebuild the dependencies.
    """
    cargo = shutil.which("cargo")
    assert cargo is not None, "the determinism test needs cargo on PATH"
    env = {**os.environ, "CARGO_TERM_COLOR": "never"}
    subprocess.run(
        [cargo, "build", "-q", "--profile", "test", "--workspace", "--examples"],
        cwd=REPO, check=True, env=env,
    )
    meta = subprocess.run(
        [cargo, "metadata", "-q", "--format-version", "1", "--no-deps"],
        cwd=REPO, check=True, capture_output=True, text=True, env=env,
    )
    binary = Path(json.loads(meta.stdout)["target_directory"]) / "debug" / "examples" / name
    out = subprocess.run([str(binary)], check=True, capture_output=True, text=True)
    return json.loads(out.stdout)


@pytest.fixture
def dist():
    return em.Gaussian(np.full(3, 0.1), 0.25 * np.eye(3))


def toy_rewards(thetas):
    """-sum (x - 1/2)^2, summed left to right as the Rust reference does."""
    out = []
    for t in thetas:
        r = 0.0
        for x in t:
            r -= (x - 0.5) * (x - 0.5)
        out.append(r)
    return np.array(out)

import os

import pytest

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("SVT_LOG", "1")

import lerobot_staterep  # noqa: E402,F401  (rendering defaults before MuJoCo loads)


@pytest.fixture(scope="session")
def toy_dataset(tmp_path_factory):
    """A small toy dataset recorded once per test session: (root, repo_id, writer)."""
    from lerobot_staterep.demos.toy import record_toy_dataset

    root = tmp_path_factory.mktemp("datasets") / "toy"
    writer = record_toy_dataset(root, "local/toy_test", num_episodes=2, seed=7)
    return root, "local/toy_test", writer

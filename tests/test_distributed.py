"""Ray's token authentication: a machine the cluster would turn away is told, in one line, how to pass the token."""

import os
import socket
import subprocess
import sys

import pytest

from romannet.distributed import ray_session
from romannet.errors import RomannetError


@pytest.fixture
def listening_address():
    """host:port of a socket that accepts connections, so that the address passes the reachability check."""
    with socket.socket() as server:
        server.bind(("127.0.0.1", 0))
        server.listen()
        yield f"127.0.0.1:{server.getsockname()[1]}"


def _without_a_token(home):
    """The environment of a machine with token authentication on and no token (no variable, an empty home)."""
    env = {k: v for k, v in os.environ.items() if k not in ("RAY_AUTH_TOKEN", "RAY_AUTH_TOKEN_PATH")}
    return {**env, "RAY_AUTH_MODE": "token", "HOME": str(home), "RAY_USAGE_STATS_ENABLED": "0"}


def test_a_machine_without_the_clusters_token_is_refused_before_any_work_in_one_line(tmp_path, listening_address):
    pytest.importorskip("ray")
    env = _without_a_token(tmp_path)
    args = ["evaluate", "--task", "block-stacking", "--goal-height", "2", "--policy", "random", "--runs", "1",
            "--ray-address", listening_address, "--out", str(tmp_path / "ev")]
    done = subprocess.run([sys.executable, "-m", "romannet", *args], env=env, capture_output=True, text=True,
                          timeout=120)
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 2 and len(lines) == 1, done.stderr
    assert f"cannot join the Ray cluster at {listening_address}" in lines[0]
    assert "export RAY_AUTH_TOKEN=" in lines[0] and "~/.ray/auth_token" in lines[0]
    assert not (tmp_path / "ev").exists()  # refused before the evaluation wrote anything
    check = f"from romannet.distributed import check_ray; check_ray(2, '{listening_address}')"
    given = subprocess.run([sys.executable, "-c", check], env={**env, "RAY_AUTH_TOKEN": "a-token"},
                           capture_output=True, text=True, timeout=60)
    assert given.returncode == 0, given.stderr  # with RAY_AUTH_TOKEN the machine has a token to present


def test_a_token_the_cluster_refuses_is_one_line_not_a_traceback(monkeypatch, tmp_path, listening_address):
    ray = pytest.importorskip("ray")
    (tmp_path / ".ray").mkdir()
    (tmp_path / ".ray" / "auth_token").write_text("the-machines-token")
    monkeypatch.setenv("HOME", str(tmp_path))
    monkeypatch.setenv("RAY_AUTH_TOKEN", "not-the-clusters-token")

    def refuse(**_):  # what ray.init raises when the cluster rejects the token (Ray 2.61's text)
        raise ray.exceptions.AuthenticationError(
            "Token authentication is enabled but the authentication token is invalid or incorrect.")

    monkeypatch.setattr(ray, "is_initialized", lambda: False)
    monkeypatch.setattr(ray, "init", refuse)
    with pytest.raises(RomannetError) as caught, ray_session(2, listening_address):
        pass
    message = str(caught.value)
    assert "\n" not in message and message.startswith(
        f"the Ray cluster at {listening_address} refused the connection: Token authentication is enabled but the "
        "authentication token is invalid or incorrect; give this machine the cluster's token")
    assert "RAY_AUTH_TOKEN" in message and "RAY_AUTH_TOKEN_PATH" in message
    # The early check left no token in Ray's cache: what ray.init reads next is the sources as they are then.
    from ray._raylet import AuthenticationTokenLoader

    monkeypatch.delenv("RAY_AUTH_TOKEN")
    loader = AuthenticationTokenLoader.instance()
    assert loader.get_raw_token(ignore_auth_mode=True) == "the-machines-token"
    loader.reset_cache()  # nor does this test leave one

import sys
import time
from itertools import count

from romannet.cli import main
from romannet.distributed import ordered_map

STACK = ["demos", "--task", "block-stacking", "--goal-height", "2", "--preset", "cpu"]


def _files(folder):
    """The folder's files but config.json, whose provenance names each command that wrote it."""
    return {path.name: path.read_bytes() for path in sorted(folder.iterdir()) if path.name != "config.json"}


def test_parallel_workers_write_the_folder_of_one_process(local_ray, tmp_path):
    assert main([*STACK, "--episodes", "3", "--out", str(tmp_path / "one")]) == 0
    # One episode first: the second worker's episode (and any beyond) is dropped, then the run continues.
    assert main([*STACK, "--episodes", "1", "--workers", "2", "--out", str(tmp_path / "two")]) == 0
    assert len(_files(tmp_path / "two")) == 2
    assert main([*STACK, "--episodes", "3", "--workers", "2", "--out", str(tmp_path / "two")]) == 0
    one, two = _files(tmp_path / "one"), _files(tmp_path / "two")
    assert list(two) == [f"episode-00000{k}.safetensors" for k in range(3)] + ["index.json"]
    assert two == one, "the same index (seeds, entries, config) and byte-identical episode files"


class _Echo:
    """Hands its item back after a pause that shrinks as the item grows, so later items tend to finish first."""

    def run(self, item: int) -> int:
        time.sleep(0.02 * (4 - item % 4))
        return item


def test_ordered_map_yields_in_item_order_and_draws_items_lazily(local_ray):
    local_ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])  # the workers cannot import this file
    try:
        actors = [local_ray.remote(num_cpus=0)(_Echo).remote() for _ in range(2)]
        drawn = []

        def endless():
            for item in count():
                drawn.append(item)
                yield item

        results = ordered_map(actors, lambda actor, item: actor.run.remote(item), endless())
        assert [next(results) for _ in range(6)] == list(range(6))
        assert len(drawn) <= 6 + 2 * len(actors), "at most two items per actor ahead"
        assert list(ordered_map(actors, lambda actor, item: actor.run.remote(item), range(5))) == list(range(5))
    finally:
        local_ray.cloudpickle.unregister_pickle_by_value(sys.modules[__name__])


def _refusal(args, capsys) -> str:
    """The one line ``romannet args`` fails with."""
    assert main(args) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1, lines
    return lines[0]


def test_bad_worker_counts_and_unreachable_addresses_are_refused_in_one_line(tmp_path, capsys):
    out = ["--episodes", "1", "--out", str(tmp_path / "d")]
    assert _refusal([*STACK, *out, "--workers", "0"], capsys) == "romannet: error: --workers must be >= 1, got 0"
    assert "cannot reach the Ray cluster at 127.0.0.1:1" in _refusal([*STACK, *out, "--ray-address", "127.0.0.1:1"],
                                                                      capsys)
    assert not (tmp_path / "d").exists(), "refused before anything is written"


def test_without_ray_one_worker_records_and_more_say_how_to_install(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray now fails
    out = ["--episodes", "1", "--out", str(tmp_path / "d")]
    assert "--workers 2 needs Ray: pip install 'romannet[ray]'" in _refusal([*STACK, *out, "--workers", "2"], capsys)
    assert main([*STACK, *out, "--workers", "1"]) == 0

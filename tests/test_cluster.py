"""Ray for the commands that scale out: a missing installation and an unreachable address are
refused with the fix; tasks and actors on a local cluster bring every job's result back once."""

from __future__ import annotations

import sys

import pytest

from scenes import cluster


def test_ray_missing_is_refused_with_the_install_line(monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # what `import ray` meets without the extra
    with pytest.raises(cluster.ClusterError, match=r'pip install -e "\.\[cluster\]"'):
        cluster.require_ray()


@pytest.mark.parametrize("scheme", ["", "ray://"])
def test_an_address_where_nothing_listens_is_refused_at_once(scheme, closed_port):
    address = f"{scheme}127.0.0.1:{closed_port}"
    with pytest.raises(cluster.ClusterError, match="no Ray cluster answers at .*ray start --head"):
        cluster.check_reachable(address)


def test_a_malformed_address_is_refused_naming_the_forms():
    with pytest.raises(cluster.ClusterError, match="auto, HOST:PORT .* ray://HOST:PORT"):
        cluster.check_reachable("headnode")


def test_auto_without_a_cluster_is_refused_naming_how_to_start_one(monkeypatch):
    pytest.importorskip("ray")
    from ray._private import services

    # A machine in no cluster: no address in the environment, no Ray processes, no record of
    # the cluster it started last.
    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    monkeypatch.setattr(services, "find_gcs_addresses", lambda: [])
    monkeypatch.setattr(services, "find_bootstrap_address", lambda temp_dir=None: None)
    with pytest.raises(cluster.ClusterError, match="found no Ray cluster .*ray start --head"):
        cluster.check_reachable("auto")


def _square(x: int) -> int:
    return x * x


class _Counter:
    """An actor's state lasts from one job to the next."""

    def __init__(self) -> None:
        self.seen = 0

    def run(self, x: int) -> tuple[int, int]:
        self.seen += 1
        return x, self.seen


@pytest.mark.slow
def test_tasks_and_actors_on_a_local_cluster_return_each_job_once():
    ray = pytest.importorskip("ray")
    # The workers cannot import a test module: send these functions by value.
    ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])
    with cluster.connect(cluster.LOCAL, cpus=2) as c:
        assert c.cpus == 2
        assert sorted(cluster.map_tasks(_square, range(7), workers=2)) == [x * x for x in range(7)]
        results = list(cluster.map_actors(_Counter, list(range(6)), workers=2))
    assert sorted(x for x, _ in results) == list(range(6))
    # Two actors shared the six jobs, each counting its own: kept, not made anew per job.
    assert max(seen for _, seen in results) >= 3

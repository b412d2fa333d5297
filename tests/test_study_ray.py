"""``guapo reproduce --ray-address``: the same jobs on a real local Ray instance (loopback, 2 CPUs, no dashboard),
started and stopped by this module, give the same outputs as the local process pool: a copy of the session's tiny
study loses four of its jobs (a learned method, the two jobs that read its trained files, and a scripted method), and
``reproduce`` on Ray reruns exactly those and reproduces the local files byte for byte.

Needs the optional extra (``pip install 'guapo_robosuite[ray]'``), which ``make install`` installs, so ``make test``
runs it; without the extra it is skipped. The local study is the session's (conftest's ``tiny_study`` fixture: made once
per pytest run, for all xdist workers), so in the whole suite this adds four tiny jobs on Ray plus Ray's start (about
8 s). The module's tests run on one pytest-xdist worker (``xdist_group``), so that one Ray instance at a time runs."""

from __future__ import annotations

import json
import shutil
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

pytestmark = [pytest.mark.ray, pytest.mark.xdist_group("ray")]
ray = pytest.importorskip("ray", reason="Ray is an optional extra: pip install 'guapo_robosuite[ray]'")

from guapo_robosuite.experiments.engines import WORKER_ENV  # noqa: E402
from guapo_robosuite.experiments.study import reproduce  # noqa: E402
from tests.test_study import SEEDS, TinyStudy  # noqa: E402


@pytest.fixture(scope="module")
def local_ray() -> Iterator[None]:
    ray.init(num_cpus=2, _node_ip_address="127.0.0.1", include_dashboard=False, log_to_driver=False,
             runtime_env={"env_vars": dict(WORKER_ENV)})
    try:
        yield
    finally:
        ray.shutdown()


def load(path: Path) -> Any:
    return json.loads(path.read_text())


#: The jobs rerun on Ray: a learned method with the two jobs that read its trained files, and a scripted one.
ON_RAY = ("guapo-seed0", "generalisation-guapo-seed0", "video-guapo-seed0", "mb-dope-seed0")


def test_jobs_resumed_on_ray_give_the_same_outputs_as_the_local_pool(local_ray: None, tiny_study: TinyStudy,
                                                                     tiny_study_copy: Path) -> None:
    local, res_local = tiny_study  # the same study on the local process pool
    on_ray = tiny_study_copy
    for job in ON_RAY:
        (on_ray / "jobs" / f"{job}.json").unlink()
    shutil.rmtree(on_ray / "runs" / "guapo-seed0")
    (on_ray / "videos" / "guapo-seed0-trial0.gif").unlink()
    res_ray = reproduce("tiny", SEEDS, on_ray, ray_address="auto", progress=False)
    assert res_ray["failed"] == [] and res_ray["jobs"].keys() == res_local["jobs"].keys()
    assert {j for j, s in res_ray["jobs"].items() if s == "ok"} == set(ON_RAY)
    assert {s for j, s in res_ray["jobs"].items() if j not in ON_RAY} == {"resumed"}
    manifest = load(on_ray / "manifest.json")
    assert manifest["engine"]["name"] == "ray" and "cluster" in manifest["engine"]
    assert {j for j, rec in manifest["jobs"].items() if rec["engine"] == "ray"} == set(ON_RAY)
    assert [r["engine"] for r in manifest["driver_runs"]] == ["local", "ray"]
    for name in ("table.json", "table.csv", "table.md", "generalisation.json"):
        assert (on_ray / name).read_bytes() == (local / name).read_bytes(), name
    for job in ON_RAY:
        assert load(on_ray / "jobs" / f"{job}.json")["result"] == load(local / "jobs" / f"{job}.json")["result"], job
    gif = "videos/guapo-seed0-trial0.gif"
    assert (on_ray / gif).read_bytes() == (local / gif).read_bytes()
    assert (on_ray / "runs/guapo-seed0/run/latest.json").is_file()

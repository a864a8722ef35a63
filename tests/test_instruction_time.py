"""The ITPI study runner, scaled down to two simulated days: cache, resume, corruption, bad input."""
import numpy as np
import pytest

from experiments import instruction_time as it


def test_runs_cache_resume_and_recompute_corrupted(tmp_path):
    settings = ("itpi_1d", "operator")
    done = it.run(days=2, seeds=1, settings=settings, cache_dir=tmp_path, workers=1, progress=False)
    assert set(done) == {("itpi_1d", 0), ("operator", 0)}
    runs = {s: it.load_run(it.cache_path(tmp_path, s, 0), s, 0, 2) for s in settings}
    for s, r in runs.items():
        assert r["cost_EUR"].shape == (192,) and np.all(r["cost_EUR"] > 0), s
        assert r["meta"]["summary"]["EQI_kgPU_d"] > 0
    # during its 1-day instruction the agent applied exactly the operator's set-points
    assert np.array_equal(runs["itpi_1d"]["DO_setpoint"][:96], runs["operator"]["DO_setpoint"][:96])
    assert np.allclose(runs["itpi_1d"]["cost_EUR"][:96], runs["operator"]["cost_EUR"][:96])

    op_path = it.cache_path(tmp_path, "operator", 0)
    agent_path = it.cache_path(tmp_path, "itpi_1d", 0)
    stamp = agent_path.stat().st_mtime_ns
    op_path.write_bytes(b"corrupted")
    it.run(days=2, seeds=1, settings=settings, cache_dir=tmp_path, workers=1, progress=False)
    assert agent_path.stat().st_mtime_ns == stamp          # finished work kept
    again = it.load_run(op_path, "operator", 0, 2)          # corrupted cache recomputed
    assert again is not None and np.allclose(again["cost_EUR"], runs["operator"]["cost_EUR"])
    assert it.load_run(op_path, "operator", 0, 3) is None   # other settings: not trusted


@pytest.mark.parametrize("kwargs, message", [
    (dict(days=10, settings=("itpi_30d",)), "longer than the run"),
    (dict(days=10, settings=("itpi_-1d",)), "negative"),
    (dict(days=0), "days must be"),
    (dict(days=10, seeds=0), "seeds must be"),
])
def test_invalid_settings_are_rejected(tmp_path, kwargs, message):
    with pytest.raises(ValueError, match=message):
        it.run(cache_dir=tmp_path, progress=False, **kwargs)


def test_unknown_setting_is_rejected():
    with pytest.raises(ValueError, match="unknown setting"):
        it.make_controller("pid")

"""The memory guard: a run that cannot fit is refused up front with the estimate and the
machine's available memory; runs that fit pass."""

import builtins

import pytest

from gelgrain import resources
from gelgrain.cli import main


def test_available_memory_from_meminfo_and_fallback(monkeypatch):
    have = resources.available_memory()
    assert have is not None and have > 0
    real_open = builtins.open

    def no_proc(path, *a, **k):
        if str(path) == "/proc/meminfo":
            raise OSError("no /proc")
        return real_open(path, *a, **k)

    monkeypatch.setattr(builtins, "open", no_proc)
    fallback = resources.available_memory()  # os.sysconf free pages
    assert fallback is not None and fallback > 0


def test_guard_refuses_what_cannot_fit_and_passes_small_runs(monkeypatch):
    assert resources.check_memory("pack", 1000) < resources.available_memory()
    monkeypatch.setattr(resources, "available_memory", lambda: 2**30)
    n_fit = (2**30 - resources.FIXED_BYTES) // resources.BYTES_PER_GRAIN["reproduce"]
    resources.check_memory("reproduce", n_fit)
    with pytest.raises(resources.InsufficientMemoryError, match="1 GiB available"):
        resources.check_memory("reproduce", n_fit + 1)
    monkeypatch.setattr(resources, "available_memory", lambda: None)  # unknown: no refusal
    resources.check_memory("reproduce", 10**12)


@pytest.mark.parametrize("argv", [
    ["reproduce", "--n", "1000000000", "--quiet"],
    ["pack", "--n", "1000000000000", "--quiet"],
    ["slump", "--n", "1000000000", "--quiet"],
])
def test_cli_refuses_a_size_that_cannot_fit(tmp_path, capsys, monkeypatch, argv):
    monkeypatch.chdir(tmp_path)
    out = ["--out", "o.gsd"] if argv[0] == "pack" else ["--out", "o"]
    assert main([*argv, *out]) == 1
    err = capsys.readouterr().err
    assert err.startswith("Error: --n") and "need about" in err and "available" in err, err
    assert "TiB" in err and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []

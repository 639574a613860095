"""Two runs of one job in one directory: the second is refused with a clear error, and the
first one's kept results are not touched (deca/jobs.py). Before, two `deca compare` of the
same table side by side shared .deca/compare-KEY/, and the --fresh of the second deleted
the first's files as it wrote them (a FileNotFoundError traceback)."""
from __future__ import annotations

import pytest

from compiler.errors import DecaError
from deca import jobs


def test_a_second_run_of_the_same_job_is_refused_and_loses_nothing(tmp_path):
    path = tmp_path / ".deca" / "compare-0123456789abcdef"
    first = jobs.journal(path, fresh=False)
    first.put("trial-0", {"success": True})
    with pytest.raises(DecaError, match="another deca run is using .*compare-0123456789abcdef"):
        jobs.journal(path, fresh=True)
    assert first.get("trial-0") == {"success": True}      # the refused --fresh deleted nothing
    first.remove()
    assert not any((tmp_path / ".deca").iterdir())          # the lock file goes with it
    again = jobs.journal(path, fresh=True)                   # free again once the first is done
    assert len(again) == 0
    again.remove()

"""File locks beside an sqlite store: one driver per suite; the lock goes with the process, kill -9 included."""

import os
import signal
import subprocess
import sys

import pytest

from urbanexp.platform.errors import UrbanexpError
from urbanexp.platform.locks import store_lock, suite_lock


def test_a_second_driver_of_the_same_suite_is_refused_in_one_line(tmp_path):
    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    with suite_lock(uri, "abc", "smoke"):
        with pytest.raises(UrbanexpError, match="suite 'smoke' is being run by another urbanexp process") as info:
            with suite_lock(uri, "abc", "smoke"):
                pass
        assert "\n" not in str(info.value)
        with suite_lock(uri, "other", "quick"):  # another suite on the same store is fine
            pass
    with suite_lock(uri, "abc", "smoke"):  # released at the end
        pass


def test_a_killed_holder_leaves_no_lock(tmp_path):
    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    code = (
        "import sys, time; from urbanexp.platform.locks import suite_lock\n"
        f"with suite_lock({uri!r}, 'abc', 'smoke'):\n    print('held', flush=True); time.sleep(60)\n"
    )
    holder = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    assert holder.stdout.readline().strip() == "held"
    with pytest.raises(UrbanexpError):
        with suite_lock(uri, "abc", "smoke"):
            pass
    os.kill(holder.pid, signal.SIGKILL)
    holder.wait()
    with suite_lock(uri, "abc", "smoke"):
        pass


def test_the_store_lock_is_a_file_beside_the_database_and_none_for_a_server(tmp_path):
    with store_lock(f"sqlite:///{tmp_path / 'mlflow.db'}"):
        assert (tmp_path / "mlflow.db.locks" / "store").exists()
    with store_lock("http://127.0.0.1:5000"):
        pass
    with pytest.raises(UrbanexpError, match="does not exist"):
        with store_lock(f"sqlite:///{tmp_path / 'missing' / 'mlflow.db'}"):
            pass

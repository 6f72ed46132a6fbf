"""The checks before any job: what they accept, and the one line for what they refuse."""

import http.server
import threading

import pytest

from urbanexp.platform.errors import ConfigError, StoreError
from urbanexp.platform.preflight import check_output_dir, check_tracking_uri


@pytest.fixture
def not_mlflow():
    """An HTTP server on a free loopback port that answers 404 to everything (some other web service)."""

    class NotFound(http.server.BaseHTTPRequestHandler):
        def do_GET(self):
            self.send_error(404)

        def log_message(self, *args):
            pass

    server = http.server.HTTPServer(("127.0.0.1", 0), NotFound)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    yield f"http://127.0.0.1:{server.server_port}"
    server.shutdown()


def test_a_web_server_that_is_no_tracking_server_is_named(not_mlflow):
    with pytest.raises(StoreError, match="answered HTTP 404 on /health: it is not an MLflow tracking server"):
        check_tracking_uri(not_mlflow)


@pytest.mark.parametrize("uri", ["file:///tmp/mlruns", "postgresql://u@db/mlflow", "databricks", "mlruns"])
def test_stores_mlflow_knows_pass_without_a_connection(uri):
    assert check_tracking_uri(uri) == uri


def test_a_new_sqlite_store_passes_and_nothing_is_created(tmp_path):
    uri = f"sqlite:///{tmp_path / 'new' / 'mlflow.db'}"
    assert check_tracking_uri(uri) == uri
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(ConfigError, match="no tracking store at"):
        check_tracking_uri(uri, must_exist=True)


def test_a_store_path_that_is_a_folder_is_refused(tmp_path):
    with pytest.raises(ConfigError, match="is not a file"):
        check_tracking_uri(f"sqlite:///{tmp_path}")


def test_an_output_folder_may_be_missing_but_not_a_file(tmp_path):
    assert check_output_dir(tmp_path / "a" / "b", "--out") == tmp_path / "a" / "b"
    assert list(tmp_path.iterdir()) == []
    (tmp_path / "f").write_text("")
    with pytest.raises(ConfigError, match="--out '.*f' is a file"):
        check_output_dir(tmp_path / "f", "--out")

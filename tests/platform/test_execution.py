import os
import signal

import pytest

from urbanexp.platform.execution import Terminated, sigterm_as_interrupt, stopped_on_purpose, stops_held


def test_a_sigterm_marks_any_error_after_it_as_a_stop_on_purpose():
    """SIGTERM sent to the whole process group can kill Ray's workers first, so the driver sees a Ray error:
    that error still counts as the stop (runs KILLED, not FAILED)."""
    assert not stopped_on_purpose(RuntimeError("a worker died"))
    with sigterm_as_interrupt() as watch:
        assert not stopped_on_purpose(RuntimeError("a worker died"))
        with pytest.raises(Terminated):
            os.kill(os.getpid(), signal.SIGTERM)
        assert watch.received and stopped_on_purpose(RuntimeError("a worker died"))
        assert stopped_on_purpose(KeyboardInterrupt())
    assert not stopped_on_purpose(RuntimeError("a worker died"))


@pytest.fixture
def default_ctrl_c():
    """Python's own SIGINT handler, as a command run from a shell has it (pytest-xdist's workers ignore SIGINT)."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


def test_a_stop_during_a_store_write_waits_for_the_write_then_stops(default_ctrl_c):
    """A SIGTERM or Ctrl-C inside ``stops_held`` (every call of a local store's client) is raised when the write is
    done, not in the middle of its commit; outside, it stops at once; a second Ctrl-C does not wait."""
    done = []
    with sigterm_as_interrupt() as watch:
        with pytest.raises(Terminated):
            with stops_held():
                os.kill(os.getpid(), signal.SIGTERM)
                done.append("write")  # reached: the stop waited
        assert done == ["write"] and watch.received and watch.pending is None
        with pytest.raises(KeyboardInterrupt):
            with stops_held():
                os.kill(os.getpid(), signal.SIGINT)
                done.append("second write")
        assert done == ["write", "second write"]
        with pytest.raises(KeyboardInterrupt):
            with stops_held():
                os.kill(os.getpid(), signal.SIGINT)
                os.kill(os.getpid(), signal.SIGINT)  # a second Ctrl-C: at once
                done.append("not reached")
        assert "not reached" not in done
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # the handlers are given back


def test_a_local_store_client_holds_stops_around_every_call(tmp_path):
    from mlflow.tracking import MlflowClient

    from urbanexp.platform.tracking import HeldStopsClient, guarded_client

    uri = f"sqlite:///{tmp_path / 'store.db'}"
    client = guarded_client(MlflowClient(tracking_uri=uri), uri)
    assert isinstance(client, HeldStopsClient)
    with sigterm_as_interrupt():
        experiment = client.create_experiment("x")
        run = client.create_run(experiment)
        with pytest.raises(Terminated):
            with stops_held():  # as if the signal came inside the client's own commit
                os.kill(os.getpid(), signal.SIGTERM)
                client.set_tag(run.info.run_id, "k", "v")
        client.set_terminated(run.info.run_id, status="KILLED")  # the cleanup's write finds the store unlocked
    assert MlflowClient(tracking_uri=uri).get_run(run.info.run_id).info.status == "KILLED"

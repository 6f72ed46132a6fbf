import os
import signal

import pytest

from urbanexp.platform.execution import Terminated, sigterm_as_interrupt, stopped_on_purpose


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

"""The pids of this test process's Ray actors of one class (of the Ray it started, not another driver's: test
files run two at a time)."""

from urbanexp.platform import reaper


def actor_pids(actor_class: str) -> list[int]:
    """The pids of this process's Ray actors of ``actor_class`` (e.g. "RolloutWorker", "JobActor")."""
    import ray

    session = ray._private.worker._global_node.get_session_dir_path()
    mine = reaper.owner_token()
    ours = reaper.holding_files_in([session]) | {pid for pid, t in reaper.marked_processes().items() if t == mine}
    found = []
    for pid in ours:
        try:
            with open(f"/proc/{pid}/cmdline", "rb") as f:
                if f.read().startswith(f"ray::{actor_class}".encode()):
                    found.append(pid)
        except OSError:
            continue
    return found

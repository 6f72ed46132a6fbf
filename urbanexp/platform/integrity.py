"""Every artifact urbanexp writes carries its SHA-256, and every reader checks it (docs/security.md).

``Tracker.log_artifact`` tags the run with one ``urbanexp.sha256/<artifact path>`` tag per file it uploads
(``digest_tags``); ``download_artifact`` compares each file it downloads with its tag (``check_download``), so
a checkpoint, an episode record, a demonstration file or the suite spec changed or damaged in the store is
refused by name instead of read. An artifact without a tag (logged before tags were written, or by another
tool) is read unchecked.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

from urbanexp.platform.errors import StoreError

SHA_TAG_PREFIX = "urbanexp.sha256/"  # + the artifact's path in the run, e.g. checkpoint/checkpoint.pt


class ArtifactChangedError(StoreError):
    """An artifact whose bytes no longer match the SHA-256 recorded when it was written."""


def sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _files(local: Path, artifact: str) -> dict[str, Path]:
    """artifact path -> local file, for a file or every file under a folder (``artifact`` "" for the run's root)."""
    if local.is_dir():
        prefix = f"{artifact}/" if artifact else ""
        return {f"{prefix}{p.relative_to(local).as_posix()}": p for p in sorted(local.rglob("*")) if p.is_file()}
    return {artifact: local}


def digest_tags(local: Path, artifact: str) -> dict[str, str]:
    """The tags that record the SHA-256 of ``local`` (a file or a folder) logged as ``artifact``."""
    return {SHA_TAG_PREFIX + name: sha256(path) for name, path in _files(local, artifact).items()}


def check_download(run, artifact: str, local: Path) -> None:
    """Raise ArtifactChangedError if a file of ``local`` (downloaded as ``artifact`` of ``run``) differs from
    the SHA-256 its tag recorded."""
    tags = run.data.tags
    for name, path in _files(local, artifact).items():
        recorded = tags.get(SHA_TAG_PREFIX + name)
        if recorded is not None and sha256(path) != recorded:
            raise ArtifactChangedError(
                f"artifact '{name}' of run {run.info.run_id} ({run.info.run_name}) does not match the SHA-256 recorded "
                "when it was written: it was changed or damaged in the store; run the suite again with --fresh "
                "(or delete that run) to make it anew"
            )

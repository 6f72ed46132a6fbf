"""Every urbanexp process computes with oneDNN capped at AVX2 unless the user set the cap (platform/numerics.py)."""

import os
import subprocess
import sys

CODE = "import os, urbanexp; print(os.environ['ONEDNN_MAX_CPU_ISA'])"


def _cap_in_a_fresh_process(**env) -> str:
    environment = {k: v for k, v in os.environ.items() if k != "ONEDNN_MAX_CPU_ISA"} | env
    return subprocess.run([sys.executable, "-c", CODE], env=environment, capture_output=True, text=True).stdout.strip()


def test_importing_urbanexp_caps_onednn_at_avx2():
    assert _cap_in_a_fresh_process() == "AVX2"


def test_a_cap_the_user_set_wins():
    assert _cap_in_a_fresh_process(ONEDNN_MAX_CPU_ISA="ALL") == "ALL"


def test_the_cap_changes_what_the_convolutions_compute():
    """The compute digest of the fingerprint moves with the cap: the cap is what makes two CPUs agree."""
    code = (
        "from urbanexp.pipelines.fingerprint import installation_fingerprint as f;"
        "print(f()['urbanexp.fingerprint.compute'].split()[0])"
    )
    digests = {
        isa: subprocess.run(
            [sys.executable, "-c", code],
            env={**os.environ, "ONEDNN_MAX_CPU_ISA": isa, "SDL_VIDEODRIVER": "offscreen"},
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
        for isa in ("AVX2", "SSE41")
    }
    assert digests["AVX2"] != digests["SSE41"]

"""scenecompiler.util.allocator: glibc's malloc set to keep freed memory (the command line does it at start).

The measure is the reference's own cost in page faults, not time: a physical reference repeated in one
process page-faults its numpy temporaries in again with glibc's defaults, and hardly at all once freed
memory is kept.  Each case runs in a fresh interpreter (the setting is for the whole process)."""
from __future__ import annotations

import os
import subprocess
import sys

import pytest

SCRIPT = r"""
import os, resource, sys, tempfile
from scenecompiler.util.allocator import keep_freed_memory
kept = keep_freed_memory()
from scenecompiler.bench.lights import lights_scene_usda
from scenecompiler.load import load_scene
from scenecompiler.reference.image import reference_image
p = os.path.join(tempfile.mkdtemp(), "lights.usda")
with open(p, "w") as f:
    f.write(lights_scene_usda(16, width=160, height=100))
scene = load_scene(p, mode="physical")
first = reference_image(scene)
r0 = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _ in range(3):
    again = reference_image(scene)
faults = resource.getrusage(resource.RUSAGE_SELF).ru_minflt - r0
print(int(kept), faults, int((again == first).all()))
"""


def _run(**env) -> tuple[bool, int, bool]:
    e = {k: v for k, v in os.environ.items() if not k.startswith("MALLOC_") and k != "SCENECOMPILER_KEEP_FREED_MEMORY"}
    e.update(SCENECOMPILER_REFERENCE_THREADS="1", **env)
    out = subprocess.run([sys.executable, "-c", SCRIPT], env=e, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    kept, faults, same = out.stdout.split()[-3:]
    return kept == "1", int(faults), same == "1"


@pytest.mark.slow
def test_kept_memory_is_not_page_faulted_again():
    kept, faults, same = _run()
    if not kept:
        pytest.skip("not glibc: the allocator is left as it is")
    off, faults_off, same_off = _run(SCENECOMPILER_KEEP_FREED_MEMORY="0")
    assert not off and same and same_off
    # glibc's defaults: thousands of faults over three references (~7,800 here); kept: a few
    assert faults_off > 1000 and faults * 10 < faults_off, (faults, faults_off)


def test_the_users_own_malloc_settings_stand():
    script = "from scenecompiler.util.allocator import keep_freed_memory as k; print(int(k()))"
    for env in ({"MALLOC_TRIM_THRESHOLD_": "131072"}, {"SCENECOMPILER_KEEP_FREED_MEMORY": "0"}):
        e = {k: v for k, v in os.environ.items() if not k.startswith("MALLOC_")}
        e.update(env)
        out = subprocess.run([sys.executable, "-c", script], env=e, capture_output=True, text=True, timeout=60)
        assert out.stdout.split()[-1] == "0", (env, out.stderr[-500:])

"""The test `scooplab test` runs over logged trials (through scooplab's pytest plugin and --scooplab-logs): one
per trial, which checks that its controller replays, its outcome re-judges, and a simulated trial re-simulates bit
for bit (skipped when the command runs with --no-resim, which sets SCOOPLAB_TEST_NO_RESIM)."""

from __future__ import annotations

import os

from scooplab.testing import assert_controller_replays, assert_outcome, assert_resim_matches


def test_trial_replays(scooplab_trial):
    assert_controller_replays(scooplab_trial)
    assert_outcome(scooplab_trial)
    if not os.environ.get("SCOOPLAB_TEST_NO_RESIM"):
        assert_resim_matches(scooplab_trial)

"""The window's bridge thread survives an unexpected error in the engine client."""

from hairstudio.gui.engine import EngineClient


def test_recover_ends_the_sent_runs_as_lost_and_leaves_a_fresh_start_to_the_next_pump():
    client = EngineClient()
    client._sent_runs.update({3, 7})
    messages = client.recover("the engine failed (OSError: x); restarted it")
    assert messages[0] == ("log", "the engine failed (OSError: x); restarted it")
    assert [m[:3] for m in messages[1:]] == [("done", 3, "lost"), ("done", 7, "lost")]
    assert client._process is None and client.restarts == 1 and not client._sent_runs

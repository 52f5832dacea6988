"""rbvk.bake.stage_times: each stage charged its own time, nested stages taken out."""
import threading
import time

from rbvk.bake.stage_times import stage, timed_bake


def test_nested_stages_are_charged_to_themselves_only():
    with timed_bake() as times:
        with stage("outer"):
            time.sleep(0.02)
            with stage("inner"):
                time.sleep(0.05)
        with stage("inner"):
            time.sleep(0.01)
    assert 0.018 <= times.seconds["outer"] < 0.045
    assert 0.058 <= times.seconds["inner"] < 0.09
    # the parts add up to the whole: what no stage holds is "other"
    text = times.summary(total=0.1)
    assert text.startswith("inner ") and "outer" in text and "other" in text


def test_outside_a_timed_bake_stages_record_nothing():
    with stage("loose"):
        pass
    with timed_bake() as times:
        pass
    assert times.seconds == {}


def test_a_bake_in_another_thread_keeps_its_own_times():
    seen = {}

    def other():
        with timed_bake() as times:
            with stage("theirs"):
                time.sleep(0.01)
        seen.update(times.seconds)

    with timed_bake() as mine:
        worker = threading.Thread(target=other)
        with stage("mine"):
            worker.start()
            worker.join()
    assert set(seen) == {"theirs"} and set(mine.seconds) == {"mine"}
